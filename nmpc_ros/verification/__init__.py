"""Verification of controllers (no ROS): regions of attraction, funnels along plans, LQR-trees."""
