"""Self-contained C code of an NMPC step: the controller's real-time iteration (CasADi sqpmethod with
the qrqp QP solver, the same nlpsol the Python 'rti' solver runs) generated to C with a small API
(c/nmpc.h), a Makefile and an example program (sources.py), built and loaded as the 'codegen' solver
(library.py)."""
