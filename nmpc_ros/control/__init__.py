"""Closed-loop control on the core: NMPC, TVLQR along a plan, and the safety supervisor around them."""
