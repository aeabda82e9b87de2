"""When the next control step is due: grid times one control period apart, in the states' time.

A step runs on the first state stamped no more than half a period before its due time (the state nearest
that time, or the first after it). The next step is due one period later; a step whose state came more than
half a period late moves the grid to that state's stamp (a late step does not make later ones catch up).
Exact due times do not hold the rate when the states jitter around the period: a simulator in 2 ms ticks
publishing at 200 Hz stamps its states 4 and 6 ms apart, and with the grid a millisecond after every
other state, half the grid times had no state before the next one (nmpc_node stepped at 100 Hz).
"""
import math

TOLERANCE_S = 1e-6  # [s] stamps are rounded to nanoseconds


def is_due(stamp: float, due: float, period: float) -> bool:
    """Whether a state stamped ``stamp`` [s] starts the step due at ``due`` [s] (``period`` [s] apart)."""
    return stamp >= due - 0.5 * period - TOLERANCE_S


def next_due(due: float, stamp: float, period: float) -> float:
    """The due time [s] of the step after the one that was due at ``due`` (-inf: the first step) and ran on
    the state stamped ``stamp`` [s]."""
    if not math.isfinite(due) or stamp > due + 0.5 * period + TOLERANCE_S:
        return stamp + period
    return due + period
