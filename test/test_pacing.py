"""When nmpc_node steps (control/pacing.py), replayed on state streams: sim_node's (2 ms ticks of 1 ms MuJoCo
steps, 200 Hz: stamps 4 and 6 ms apart, the node's first step on any of them), jittered ones, faster and
slower ones."""
import math

import numpy as np
import pytest

from nmpc_ros.control.pacing import is_due, next_due

SECONDS, PERIOD_S = 20.0, 0.005


def sim_stamps(publish_period: float) -> list:
    """The stamps [s] sim_node publishes: time advances by 1 ms steps (summed as MuJoCo does), two a tick; a
    state on the first tick at or after each publish time, the next one a period later (or at that tick, if it
    was later); stamps rounded to ns as in a header."""
    stamps, t, next_publish = [], 0.0, 0.0
    for tick in range(int(round(SECONDS / 0.002))):
        t += 0.001
        t += 0.001
        if t >= next_publish - 1e-9:
            stamps.append(round(t * 1e9) * 1e-9)
            next_publish = max(next_publish + publish_period, t)
    return stamps


def steps_on(stamps, period: float = PERIOD_S, missed=frozenset()) -> list:
    """The stamps a node at ``period`` steps on; it never sees the states whose index is in ``missed`` (each
    overwritten while the step before computed)."""
    steps, due = [], -math.inf
    for i, stamp in enumerate(stamps):
        if i not in missed and is_due(stamp, due, period):
            steps.append(stamp)
            due = next_due(due, stamp, period)
    return steps


def at_most_one_step_per_period(steps, period: float = PERIOD_S) -> bool:
    """No catch-up: in every span of 10 periods from a step, at most 11 steps."""
    steps = np.asarray(steps)
    return all(np.sum((steps >= s) & (steps < s + 10 * period - 1e-9)) <= 11 for s in steps[::7])


@pytest.mark.parametrize('first', range(4))
def test_states_4_and_6_ms_apart_are_each_stepped_from_every_start_phase(first):
    stamps = sim_stamps(PERIOD_S)[first:]
    assert {round(b - a, 6) for a, b in zip(stamps, stamps[1:])} == {0.004, 0.006}
    assert steps_on(stamps) == stamps


@pytest.mark.parametrize('first', range(4))
def test_a_missed_state_costs_its_own_step_not_half_the_rate(first):
    """A state missed every 97 (a late step): with exact due times the grid could then sit a millisecond
    after every other state, and the node stepped at 100 Hz."""
    stamps = sim_stamps(PERIOD_S)[first:]
    missed = set(range(3, len(stamps), 97))
    steps = steps_on(stamps, missed=missed)
    assert len(steps) == len(stamps) - len(missed)
    assert at_most_one_step_per_period(steps)


@pytest.mark.parametrize('jitter', [0.0005, 0.001, 0.002])
def test_states_at_the_rate_with_jitter_are_stepped_at_the_rate(jitter):
    """States at 200 Hz, each off its time by up to ``jitter`` s (uniform): at least 99 % are stepped."""
    times = np.arange(0.0, SECONDS, PERIOD_S)
    stamps = np.sort(times + np.random.default_rng(3).uniform(-jitter, jitter, times.size))
    steps = steps_on(stamps)
    assert len(steps) >= 0.99 * len(stamps)
    assert at_most_one_step_per_period(steps)


def test_faster_states_are_stepped_at_the_rate():
    stamps = sim_stamps(0.001)                                   # every tick: 500 Hz
    steps = steps_on(stamps)
    assert abs(len(steps) - SECONDS / PERIOD_S) <= 2
    assert at_most_one_step_per_period(steps)
    assert len(steps_on(sim_stamps(0.010), period=0.020)) == pytest.approx(SECONDS / 0.020, abs=2)  # 100 on 50 Hz


def test_slower_states_are_each_stepped():
    stamps = sim_stamps(0.010)
    assert steps_on(stamps) == stamps


def test_a_step_more_than_half_a_period_late_moves_the_grid_to_its_state():
    assert next_due(1.000, 1.0121, 0.005) == pytest.approx(1.0171)  # late by 2.4 periods: from its state on
    assert next_due(1.000, 1.0020, 0.005) == pytest.approx(1.005)   # late by less than half: the grid stays
    assert next_due(1.000, 0.9990, 0.005) == pytest.approx(1.005)   # early (the nearest state)
    assert next_due(-math.inf, 3.0, 0.005) == pytest.approx(3.005)  # the first step starts the grid
    assert is_due(0.9975, 1.0, 0.005) and not is_due(0.9974, 1.0, 0.005)
