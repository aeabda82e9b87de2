"""Peer implementations for the benchmarks: the cart-pole swing-up (bench/trajopt.py: a textbook CasADi Opti,
Drake) and closed-loop NMPC (bench/nmpc_closed_loop.py: a textbook CasADi Opti NMPC, do-mpc)."""
