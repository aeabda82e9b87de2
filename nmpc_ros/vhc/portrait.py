"""The phase portrait (θ, θ̇) of the reduced dynamics on a constraint: level sets of the integral of
motion through several rest points, the chosen orbit, and a closed-loop trajectory.

    python -m nmpc_ros.vhc.portrait --out vhc.png [--coefficients 0 1] [--amplitude 0.3] [--pole-mass-scale 1]

runs the transverse LQR on the MuJoCo cart-pole (sim_node's Simulator core, 200 Hz) from rest at
θ = π + 0.2, x = 0.05 and prints the envelope of |I| and |y| per second.
"""
import argparse

import numpy as np

from ..plotting import pyplot
from .reduced import Constraint, theta_rate_squared


def plot(path, con: Constraint, orbit, trajectory=None, title=''):
    """PNG at ``path``: level sets I = 0 through rest at θ_c ± a for a few a, the orbit (bold) and
    ``trajectory`` (θ (M,), θ̇ (M,)) of a closed loop."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 5.5))
    amp = orbit.theta0 - con.center
    for a in np.linspace(0.25, 1.5, 6) * amp:
        grid = np.linspace(con.center + a, con.center - a, 800)
        Y = theta_rate_squared(con, grid, 0.0)
        w = np.sqrt(np.where(Y >= -1e-6 * Y.max(), np.clip(Y, 0, None), np.nan))  # NaN beyond a turning point
        ax.plot(grid - con.center, w, color='0.7', lw=0.8)
        ax.plot(grid - con.center, -w, color='0.7', lw=0.8)
    ax.plot(orbit.theta - con.center, orbit.dtheta, color='C3', lw=2.2, label=f'orbit, amplitude {amp:.2f} rad')
    if trajectory is not None:
        ax.plot(trajectory[0] - con.center, trajectory[1], color='C0', lw=0.7, label='closed loop (MuJoCo)')
        ax.plot(trajectory[0][0] - con.center, trajectory[1][0], 'o', color='C0')
    ax.set_xlabel('θ - π [rad]')
    ax.set_ylabel('θ̇ [rad/s]')
    ax.set_title(title or f'reduced dynamics on x = Φ(θ), Φ coefficients {con.coefficients}')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper right', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    from sim_node.sim import Simulator  # the demonstration's plant (the sim core, no ROS)
    from .. import config, problems
    from ..control import settings
    from ..cli.arguments import output_file
    from .reduced import oscillation
    from .transverse import TransverseLQR
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', required=True)
    ap.add_argument('--coefficients', type=float, nargs='+', default=[0.0, 1.0])
    ap.add_argument('--amplitude', type=float, default=0.3)
    ap.add_argument('--pole-mass-scale', type=float, default=1.0)
    ap.add_argument('--seconds', type=float, default=10.0)
    args = ap.parse_args(argv)
    try:   # every refusal as argparse's (usage, the reason, exit 2), before the simulation
        output_file('--out', args.out)
        for option in ('amplitude', 'seconds'):
            if not 0 < getattr(args, option) < np.inf:
                raise ValueError(f'--{option}: must be finite and > 0, got {getattr(args, option)}')
        model = problems.model_of(settings.configured('cartpole'))
        con = Constraint(model, args.coefficients)
        orbit = oscillation(con, args.amplitude)
        lqr = TransverseLQR(con, orbit, args.amplitude)
        sim = Simulator(config.config_dir() / 'models' / 'cartpole.xml', initial_qpos=[0.05, np.pi + 0.2],
                        command_timeout=1.0, body_mass_scale={'pole': args.pole_mass_scale})
    except ValueError as e:
        ap.error(str(e))
    t, x, z = run(sim, lqr, args.seconds, model.u_min[0], model.u_max[0])
    for k in range(int(args.seconds)):
        sel = (t >= k) & (t < k + 1)
        print(f'{k:2d}-{k + 1:2d} s: max |I| {np.abs(z[sel, 0]).max():.4f} rad²/s², max |y| '
              f'{np.abs(z[sel, 1]).max():.4f} m, θ - π in [{x[sel, 1].min() - np.pi:+.4f}, '
              f'{x[sel, 1].max() - np.pi:+.4f}] rad')
    print(f'orbit period {orbit.period:.4f} s; pole mass x{args.pole_mass_scale}')
    plot(args.out, con, orbit, (x[:, 1], x[:, 3]))
    print(f'wrote {args.out}')


def run(sim, lqr, seconds: float, u_lb: float, u_ub: float, rate: float = 200.0):
    """The transverse LQR closed around ``sim`` at ``rate`` [Hz]: times (M,), states (M, 4), z (M, 3)."""
    steps = int(round(1.0 / rate / sim.timestep))
    log = []
    for _ in range(int(round(seconds * rate))):
        s = sim.state()
        x = np.concatenate([s.position, s.velocity])
        sim.set_command([lqr.control(x, u_lb, u_ub)])
        sim.step(steps)
        log.append((s.t, x, lqr.coordinates(x)))
    t, x, z = (np.array(v) for v in zip(*log))
    return t, x, z


if __name__ == '__main__':
    main()
