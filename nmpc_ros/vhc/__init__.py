"""Virtual holonomic constraints for a two-degree-of-freedom, one-input robot (the cart-pole): the reduced
dynamics on x = Φ(θ), its integral of motion and periodic orbits (reduced.py), and the orbit's
stabilization by a transverse LQR from a periodic Riccati equation (transverse.py). Shiriaev, Perram and
Canudas-de-Wit, IEEE TAC 50(8), 2005; Shiriaev, Freidovich et al. 2010 for the transverse linearization."""
