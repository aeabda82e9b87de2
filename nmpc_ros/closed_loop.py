"""Figures of a recorded closed-loop run (no ROS): settling, final error, effort, and a plot."""
import numpy as np

from .control.reference import wrap_near
from .plotting import pyplot


def settle_time(t, error, tol: float):
    """The first time after which |error| < tol until the end of the record, or None."""
    outside = np.flatnonzero(np.abs(error) >= tol)
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return None
    return float(t[outside[-1] + 1])


def summarize(t, x, tu, u, goal, watch, tol, angles=(), since=None) -> dict:
    """t (M,) [s], x (M, nx) recorded states; tu (K,), u (K, nu) recorded commands; goal (nx,); ``watch``:
    indices of the states whose settling is timed, each within its ``tol`` (same length) of the goal, from
    the first command on, or from ``since`` [s] if later (the goal's last change; angles: indices wrapped to
    within π of the goal). Control starts at the first non-zero command (zeros are the safe command);
    settle_time_s counts from ``judged_from_s``, the later of the two."""
    watch, tol = list(watch), np.asarray(tol, float)
    xw = np.array([wrap_near(xi, goal, list(angles)) for xi in x])
    err = np.abs(xw[:, watch] - goal[watch]) / tol    # < 1: within tolerance
    active = np.flatnonzero(np.any(np.asarray(u).reshape(len(tu), -1) != 0, axis=1)) if len(tu) else []
    start = float(tu[active[0]]) if len(active) else float(t[0])
    judged = start if since is None else max(start, float(since))
    after = t >= judged
    settled = settle_time(t[after], err[after].max(axis=1), 1.0) if after.any() else None
    return {'samples': int(len(t)), 'duration_s': float(t[-1] - t[0]) if len(t) else 0.0,
            'control_start_s': start, 'judged_from_s': judged,
            'settle_time_s': None if settled is None else settled - judged,
            'held_s': None if settled is None else float(t[-1] - settled),
            'final_error': (np.abs(xw[-1, watch] - goal[watch])).tolist(), 'final_state': xw[-1].tolist(),
            'goal': np.asarray(goal).tolist(),
            'final_state_error': np.abs(xw[-1] - goal).tolist(),
            'final_state_error_norm': float(np.linalg.norm(xw[-1] - goal)),
            'max_abs_u': np.max(np.abs(u), axis=0).tolist() if len(u) else [],
            'any_nan_command': bool(len(u) and not np.all(np.isfinite(u)))}


def touchdown(t, x, goal, state: int, height: float, watch, tol, start: float, angles=()):
    """The first time from ``start`` [s] on at which state ``state`` (a height) is at most ``height`` above
    its goal: {time_s (after start), state, error (|x - goal| of the ``watch`` indices), landed (each
    within its ``tol``)}, or None if it never comes down."""
    down = np.flatnonzero((t >= start) & (x[:, state] <= goal[state] + height))
    if down.size == 0:
        return None
    xk = wrap_near(x[down[0]], goal, list(angles))
    err = np.abs(xk[list(watch)] - np.asarray(goal)[list(watch)])
    return {'time_s': float(t[down[0]] - start), 'state': xk.tolist(), 'error': err.tolist(),
            'landed': bool(np.all(err < np.asarray(tol, float)))}


def control_integral(tu, u, weights, start: float, end: float) -> float:
    """∫ weights·u dt [e.g. N s] of the zero-order-held commands u (K, nu) issued at times tu (K,) [s],
    over [start, end] (fuel, when ``weights`` picks the thrust)."""
    tu, u = np.asarray(tu, float), np.asarray(u, float)
    if len(tu) == 0:
        return 0.0
    edges = np.clip(np.append(tu, max(end, tu[-1])), start, end)
    return float(np.sum((u @ np.asarray(weights, float)) * np.diff(edges)))


def plan_error(t, x, plan, start: float, states, angles=()) -> dict:
    """The Euclidean error of the ``states`` (indices) against ``plan`` (t_p (P,), x_p (P, nx), u_p) followed
    from time ``start`` [s], over the plan's duration: RMS and max; angles wrapped to (-π, π]."""
    tp, xp = np.asarray(plan[0], float), np.asarray(plan[1], float)
    inside = (t >= start) & (t <= start + tp[-1])
    if not np.any(inside):
        return None
    ref = np.stack([np.interp(t[inside] - start, tp, xp[:, i]) for i in range(xp.shape[1])], axis=1)
    d = x[inside] - ref
    for a in angles:
        d[:, a] = (d[:, a] + np.pi) % (2 * np.pi) - np.pi
    e = np.linalg.norm(d[:, list(states)], axis=1)
    return {'rms': float(np.sqrt(np.mean(e ** 2))), 'max': float(e.max()),
            'tracked_s': float(t[inside][-1] - t[inside][0]), 'plan_duration_s': float(tp[-1])}


def plot_run(path, t, x, tu, u, goal, state_names, control_names, title, settled=None, angles=(), changes=()):
    """PNG of positions, velocities (goal dashed) and commands against time [s]; the ``angles`` (state
    indices) drawn wrapped to within π of the goal, so that upright is at the goal whichever way round.
    ``changes``: the goal's live changes [(time [s], goal (nx,))], each marked by a vertical line, the goal a
    step from ``goal`` (the one before them) to each in turn."""
    nq = len(state_names) // 2
    goals = [(t[0], np.asarray(goal, float))] + [(tc, np.asarray(g, float)) for tc, g in changes]
    x = np.array([wrap_near(xi, goals[-1][1], list(angles)) for xi in x]) if len(x) else x
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 8))
    times = [tg for tg, _ in goals] + [max(t[-1], goals[-1][0])]
    for ax, cols in ((axes[0], range(nq)), (axes[1], range(nq, 2 * nq))):
        for j in cols:
            (line,) = ax.plot(t, x[:, j], label=state_names[j])
            ax.step(times, [g[j] for _, g in goals] + [goals[-1][1][j]], where='post', ls='--', lw=0.8,
                    color=line.get_color())
    for j, name in enumerate(control_names):
        axes[2].step(tu, u[:, j], where='post', label=name)
    for ax, label in zip(axes, ('position', 'velocity', 'command')):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        first = ax is axes[0]   # (the vertical lines named in its legend only)
        if settled is not None:
            ax.axvline(settled, color='k', lw=0.8, ls=':', label='settled' if first else None)
        for k, (tc, _) in enumerate(changes):
            ax.axvline(tc, color='gray', lw=0.8, ls='--', label='setpoint set live' if first and k == 0 else None)
        ax.legend(loc='best', fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel('sim time [s]')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
