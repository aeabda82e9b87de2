"""When nmpc_node steps (control/pacing.py), replayed on state streams: sim_node's (2 ms ticks of 1 ms MuJoCo
steps, 200 Hz: stamps 4 and 6 ms apart, the node's first step on any of them), jittered ones, faster and
slower ones, and Unix-time stamps."""
import numpy as np
import pytest

from nmpc_ros.control.pacing import StepGrid

SECONDS, PERIOD_S = 20.0, 0.005


def sim_stamps(publish_period: float) -> list:
    """The stamps [s] sim_node publishes: time advances by 1 ms steps (summed as MuJoCo does), two a tick; a
    state on the first tick at or after each publish time, the next one a period later (or at that tick, if it
    was later); stamps rounded to ns as in a header."""
    stamps, t, next_publish = [], 0.0, 0.0
    for _ in range(int(round(SECONDS / 0.002))):
        t += 0.001
        t += 0.001
        if t >= next_publish - 1e-9:
            stamps.append(round(t * 1e9) * 1e-9)
            next_publish = max(next_publish + publish_period, t)
    return stamps


def jittered(rate_period: float, jitter: float, seed: int = 3, offset: float = 0.0) -> np.ndarray:
    """States every ``rate_period`` s for SECONDS, each off its time by up to ``jitter`` s (uniform)."""
    times = np.arange(0.0, SECONDS, rate_period)
    return offset + np.sort(times + np.random.default_rng(seed).uniform(-jitter, jitter, times.size))


def steps_on(stamps, period: float = PERIOD_S, missed=frozenset()) -> np.ndarray:
    """The stamps a node at ``period`` steps on; it never sees the states whose index is in ``missed`` (each
    overwritten while the step before computed)."""
    grid, steps = StepGrid(period), []
    for i, stamp in enumerate(stamps):
        if i not in missed and grid.arrived(stamp):
            steps.append(stamp)
            grid.stepped(stamp)
    return np.array(steps)


def at_most_one_step_per_period(steps, period: float = PERIOD_S) -> bool:
    """No catch-up: in every span of 10 periods from a step, at most 11 steps."""
    return all(np.sum((steps >= s) & (steps < s + 10 * period - 1e-9)) <= 11 for s in steps)


@pytest.mark.parametrize('first', range(4))
def test_states_4_and_6_ms_apart_are_each_stepped_from_every_start_phase(first):
    stamps = sim_stamps(PERIOD_S)[first:]
    assert {round(b - a, 6) for a, b in zip(stamps, stamps[1:])} == {0.004, 0.006}
    assert list(steps_on(stamps)) == stamps


@pytest.mark.parametrize('first', range(4))
def test_a_missed_state_costs_its_own_step_not_half_the_rate(first):
    """A state missed every 97 (a late step): with exact due times the grid could then sit a millisecond
    after every other state, and the node stepped at 100 Hz."""
    stamps = sim_stamps(PERIOD_S)[first:]
    missed = set(range(3, len(stamps), 97))
    assert len(steps_on(stamps, missed=missed)) == len(stamps) - len(missed)


@pytest.mark.parametrize('jitter', [0.0005, 0.001, 0.002])
def test_states_at_the_rate_with_jitter_are_stepped_at_the_rate(jitter):
    """States at 200 Hz, each off its time by up to ``jitter`` s: at least 99 % are stepped."""
    stamps = jittered(PERIOD_S, jitter)
    assert len(steps_on(stamps)) >= 0.99 * len(stamps)


def test_jittered_states_twice_the_rate_are_stepped_every_period():
    """100 Hz states off by up to 1 ms, a 50 Hz loop: the state nearest each due time, so 20 +- 2 ms apart
    (with a window of half the period, 10 ms, the one before or after it: 10, 20 or 30 ms)."""
    steps = steps_on(jittered(0.010, 0.001), period=0.020)
    gaps = np.diff(steps)
    assert np.all(np.abs(gaps - 0.020) <= 0.002 + 1e-9), np.unique(np.round(gaps, 3))


@pytest.mark.parametrize('spacing', [0.001, 0.002])
def test_faster_states_are_stepped_at_the_rate_on_the_state_nearest_each_due_time(spacing):
    """1000 and 500 Hz states, a 200 Hz loop: never above the rate, also with runs of 5 missed states."""
    stamps = np.round(np.arange(0.0, SECONDS, spacing) + spacing, 9)
    steps = steps_on(stamps)
    assert abs(len(steps) - SECONDS / PERIOD_S) <= 1
    assert np.all(np.abs(np.diff(steps) - PERIOD_S) <= spacing + 1e-9)   # each within spacing / 2 of its due time
    runs = range(11, len(stamps), 211)
    steps = steps_on(stamps, missed={i + j for i in runs for j in range(5)})
    assert SECONDS / PERIOD_S - 2 * len(runs) - 1 <= len(steps) <= SECONDS / PERIOD_S + 1
    assert at_most_one_step_per_period(steps)


def test_slower_states_are_each_stepped():
    stamps = sim_stamps(0.010)
    assert list(steps_on(stamps)) == stamps


def test_unix_time_stamps_keep_the_grid():
    """200 Hz states stamped with a Unix time (1.7e9 s, ns in the header): a running sum of 5 ms would round
    each due time up by 0.07 us and slip a state every ~4 min; anchor + k period does not."""
    times = np.arange(0.0, 600.0, PERIOD_S)
    rng = np.random.default_rng(5)
    ns = 1_700_000_000 * 10**9 + np.round((times + rng.uniform(-5e-4, 5e-4, times.size)) * 1e9).astype(np.int64)
    stamps = [int(n // 10**9) + int(n % 10**9) * 1e-9 for n in np.sort(ns)]
    assert len(steps_on(stamps)) == len(stamps)


def test_a_step_later_than_the_window_moves_the_grid_to_its_state():
    grid = StepGrid(0.005)
    assert grid.arrived(1.000)        # the first state starts the grid
    grid.stepped(1.000)
    assert grid.arrived(1.005)
    grid.stepped(1.005)
    assert grid.due == pytest.approx(1.010)
    assert not grid.arrived(1.0065)   # 3.5 ms early: outside the window (half the states' spacing, 1.6 ms)
    assert grid.arrived(1.0095)       # 0.5 ms early
    grid.stepped(1.0095)
    assert grid.due == pytest.approx(1.015)   # the grid stays
    assert grid.arrived(1.0251)
    grid.stepped(1.0251)              # 2 periods late: the grid moves to it
    assert grid.due == pytest.approx(1.0301)
    grid.restart()
    assert grid.arrived(0.5)          # the states' time went back: due again
