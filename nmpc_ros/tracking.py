"""Figures of a recorded run that follows a planned path in the plane (a mobile base; no ROS): position
and heading errors against the plan at the same times, and an x-y plot of reference beside actual."""
import numpy as np

from .control.reference import PlanReference
from .plotting import pyplot


def errors(t, x, plan, start: float) -> dict:
    """Recorded poses x (M, 3) [x, y, theta] at times t (M,) [s] against ``plan`` (t_p (P,), x_p (P, 3),
    u_p (P, 2)) followed from time ``start`` [s], over the plan's duration: RMS and max of the position
    error |(x, y) - (x, y)_ref| [m] and of the heading error wrapped to (-π, π] [rad]."""
    ref = PlanReference(*plan)
    inside = (t >= start) & (t <= start + ref.T)
    if not np.any(inside):
        raise ValueError(f'no recorded state within the plan ({start:.3f} .. {start + ref.T:.3f} s)')
    x_ref = ref.at(t[inside] - start)[0]
    pos = np.linalg.norm(x[inside, :2] - x_ref[:, :2], axis=1)
    head = np.abs((x[inside, 2] - x_ref[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    return {'position_error_rms_m': float(np.sqrt(np.mean(pos ** 2))), 'position_error_max_m': float(pos.max()),
            'heading_error_rms_rad': float(np.sqrt(np.mean(head ** 2))), 'heading_error_max_rad': float(head.max()),
            'tracked_s': float(t[inside][-1] - t[inside][0]), 'plan_duration_s': ref.T}


def plot_path(path, t, x, tu, u, plan, start: float, control_names, title):
    """PNG: the x-y path (plan dashed, actual solid), the position error and the commands against time."""
    ref = PlanReference(*plan)
    plt = pyplot()
    fig = plt.figure(figsize=(10, 8))
    ax = fig.add_subplot(2, 1, 1)
    ax.plot(ref.x[:, 0], ref.x[:, 1], '--', color='0.4', label='plan')
    ax.plot(x[:, 0], x[:, 1], label='actual (/odom)')
    ax.plot(*ref.x[0, :2], 'ko', ms=4)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_title(title)
    ax.legend(loc='best', fontsize=8)
    ax.grid(True, alpha=0.3)
    err = np.linalg.norm(x[:, :2] - ref.at(t - start)[0][:, :2], axis=1)
    ax2 = fig.add_subplot(4, 1, 3)
    ax2.plot(t, 100 * err)
    ax2.set_ylabel('position error [cm]')
    ax3 = fig.add_subplot(4, 1, 4, sharex=ax2)
    for j, name in enumerate(control_names):
        ax3.step(tu, u[:, j], where='post', label=name)
    ax3.set_ylabel('command')
    ax3.set_xlabel('sim time [s]')
    ax3.legend(loc='best', fontsize=8)
    for a in (ax2, ax3):
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def format_errors(e: dict) -> str:
    return (f'  tracking over {e["tracked_s"]:.2f} s of the {e["plan_duration_s"]:.2f} s plan: position error RMS '
            f'{100 * e["position_error_rms_m"]:.2f} cm, max {100 * e["position_error_max_m"]:.2f} cm; heading error '
            f'RMS {e["heading_error_rms_rad"]:.4f} rad, max {e["heading_error_max_rad"]:.4f} rad')
