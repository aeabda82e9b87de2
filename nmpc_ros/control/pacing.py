"""When the next control step is due: grid times one control period apart, in the states' time.

A step runs on the first state stamped at most a window before its due time: half the period, or half the
states' spacing if they come faster (so the state nearest the due time, or the first after it). The next
step is due one period later; a step whose state came more than the window late moves the grid to that
state's stamp (a late step does not make later ones catch up). Exact due times do not hold the rate when
the states jitter around the period: a simulator in 2 ms ticks publishing at 200 Hz stamps its states 4 and
6 ms apart, and with the grid a millisecond after every other state, half the grid times had no state
before the next one (nmpc_node stepped at 100 Hz). Due times are anchor + k period, not a running sum (one
float step of a Unix time is 0.24 us).
"""
import collections
import math

TOLERANCE_S = 1e-6  # [s] a state this close to a window's edge is inside it
SPACING_SAMPLES = 50  # the latest stamps kept: the states' spacing is their mean (nmpc_node: also their rate)


class StepGrid:
    """The due times of steps ``period`` [s] apart, for states whose stamps [s] are given as they arrive."""

    def __init__(self, period: float):
        self.period = period
        self.stamps = collections.deque(maxlen=SPACING_SAMPLES)
        self.restart()

    def restart(self):
        """Forget the grid and the stamps (the states' time went back): the next state is due."""
        self.anchor, self.k = None, 0
        self.stamps.clear()

    @property
    def due(self) -> float:
        """The next step's due time [s] (-inf before the first step)."""
        return -math.inf if self.anchor is None else self.anchor + self.k * self.period

    def window(self) -> float:
        """[s] half the period, or half the states' mean spacing if that is shorter."""
        n = len(self.stamps)
        spacing = (self.stamps[-1] - self.stamps[0]) / (n - 1) if n > 1 else self.period
        return 0.5 * min(self.period, spacing) if spacing > 0 else 0.5 * self.period

    def arrived(self, stamp: float) -> bool:
        """A state stamped ``stamp`` came: whether it starts the step that is due."""
        self.stamps.append(stamp)
        return self.is_due(stamp)

    def is_due(self, stamp: float) -> bool:
        return stamp >= self.due - self.window() - TOLERANCE_S

    def stepped(self, stamp: float):
        """A step ran on the state stamped ``stamp`` (a due one): the next is due a period later on the grid,
        or a period after ``stamp`` if it came more than the window late."""
        if self.anchor is None or stamp > self.due + self.window() + TOLERANCE_S:
            self.anchor, self.k = stamp, 1
        else:
            self.k += 1
