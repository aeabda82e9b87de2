"""Routes for the flat outputs: timed waypoints, split into legs from rest to rest, and named paths.

Waypoints are rows [t, p1, p2, mode]: reach the point (p1, p2) [m] at time t [s] (after the start at
t = 0). mode 1: pass through it, driving forwards; -1: driving backwards; 2 / -2: the same, and come to
rest there. The last waypoint is always a rest. The direction may only change at a rest (a cusp).
"""
from dataclasses import dataclass

import numpy as np

MODES = (1, -1, 2, -2)
MIN_STEP = 1e-6   # [m] consecutive points closer than this coincide


class RouteError(ValueError):
    """A request that describes no flat plan (waypoints, start, goal); the message says which and why."""


@dataclass
class Leg:
    """One motion from rest to rest: times t (M,) [s], points (M, 2) [m], direction eta (+1 / -1)."""

    t: np.ndarray
    points: np.ndarray
    eta: int


def rows_of(values) -> np.ndarray:
    """Waypoint rows (K, 4) from a flat list [t, p1, p2, mode, ...]."""
    v = np.asarray(values, float).reshape(-1)
    if v.size == 0 or v.size % 4:
        raise RouteError(f'waypoints: need rows of 4 numbers [t, p1, p2, mode], got {v.size} numbers')
    return v.reshape(-1, 4)


def legs(start, rows, time_scale: float = 1.0) -> list:
    """The legs from the point ``start`` (2,) at t = 0 through ``rows`` (K, 4), times multiplied by
    ``time_scale``. Raises RouteError for non-finite values, times not increasing, coincident
    consecutive points, an unknown mode, or a change of direction without a rest."""
    rows = np.asarray(rows, float)
    if not np.all(np.isfinite(rows)):
        raise RouteError('waypoints: every value must be finite')
    t = np.concatenate([[0.0], rows[:, 0]])
    points = np.vstack([np.asarray(start, float)[:2], rows[:, 1:3]])
    bad_t = np.flatnonzero(np.diff(t) <= 0)
    if bad_t.size:
        k = bad_t[0]
        raise RouteError(f'waypoints: times must increase from 0 s (the start); waypoint {k + 1} at '
                         f'{t[k + 1]:g} s follows {"the start" if k == 0 else f"waypoint {k}"} at {t[k]:g} s')
    same = np.flatnonzero(np.linalg.norm(np.diff(points, axis=0), axis=1) < MIN_STEP)
    if same.size:
        k = same[0]
        raise RouteError(f'waypoints: waypoint {k + 1} at {points[k + 1].tolist()} coincides with '
                         f'{"the start" if k == 0 else f"waypoint {k}"}; consecutive points must differ')
    modes = rows[:, 3]
    if not np.all(np.isin(modes, MODES)):
        raise RouteError(f'waypoints: mode must be one of {MODES} (±1 pass, ±2 rest; sign = direction), '
                         f'got {modes.tolist()}')
    out, first = [], 0
    for k in range(len(rows)):
        eta = int(np.sign(modes[k]))
        if k > first and eta != int(np.sign(modes[k - 1])):
            raise RouteError(f'waypoints: the direction changes at waypoint {k} without a rest there '
                             f'(mode ±2 makes it a rest, a cusp)')
        if abs(modes[k]) == 2 or k == len(rows) - 1:
            out.append(Leg(time_scale * t[first:k + 2], points[first:k + 2], eta))
            first = k + 1
    return out


def figure_eight(duration: float, size=(2.0, 1.0), samples: int = 48, ramp: float = 0.1) -> np.ndarray:
    """Waypoint rows of a figure-eight (a lemniscate of Gerono) size[0] x size[1] [m] flown in ``duration``
    [s] from its centre and back, p(s) = (size[0]/2 sin s, size[1]/2 sin 2s), s: 0 -> 2π, setting off at
    atan2(size[1], size[0]/2) from the first axis. The parameter speed ramps up and down over ``ramp``
    of the duration each (cosine ramps) and is constant between; ``samples`` points, the last a rest."""
    t = np.linspace(0.0, duration, samples + 1)[1:]
    tr = ramp * duration
    rate = 2 * np.pi / (duration - tr)          # ∫ ds = rate (duration - tr) = 2π

    def s_of(t):
        up = rate * (t / 2 - tr * np.sin(np.pi * t / tr) / (2 * np.pi))
        return np.where(t < tr, up, rate * (tr / 2 + t - tr))

    s = np.where(t <= duration / 2, s_of(t), 2 * np.pi - s_of(duration - t))
    p = np.stack([size[0] / 2 * np.sin(s), size[1] / 2 * np.sin(2 * s)], axis=1)
    modes = np.ones(samples)
    modes[-1] = 2
    return np.column_stack([t, p, modes])


PATHS = {'figure_eight': figure_eight}
