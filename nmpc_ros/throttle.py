"""Rate limits for repeated warnings, one per kind: a burst of one kind never hides another kind."""
import time

MAX_KINDS = 64   # kinds remembered at most, beyond the recent ones (a kind made from a message can hold a name)


class Throttle:
    """``ready(kind)`` is True at most once per ``period`` s (steady clock) for each kind."""

    def __init__(self, period: float = 1.0, clock=time.monotonic):
        self.period, self.clock, self.last = period, clock, {}

    def ready(self, kind: str) -> bool:
        now = self.clock()
        if now - self.last.get(kind, -float('inf')) < self.period:
            return False
        if len(self.last) >= MAX_KINDS:
            self.last = {k: t for k, t in self.last.items() if now - t < self.period}
        self.last[kind] = now
        return True
