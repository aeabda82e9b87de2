"""Peer implementations of the cart-pole swing-up for bench/trajopt.py: a textbook CasADi Opti and Drake."""
