"""``nmpc-ros roa``: the region of attraction of the saturated goal LQR, certified and simulated on MuJoCo."""
import json
import time

import numpy as np

from .. import config, problems
from ..verification import roa, settings, simulation
from .arguments import output_file


def add_parser(sub):
    p = sub.add_parser('roa', help='region of attraction of the goal LQR: a sound certificate and a MuJoCo estimate')
    p.add_argument('--robot', default='pendulum', help='config/<robot>.yaml with an nmpc_ros_verification section')
    p.add_argument('--samples', type=int, default=2000,
                   help='random starts in the searched level set for the simulated estimate (default 2000)')
    p.add_argument('--verify', type=int, default=10_000,
                   help='random starts inside the certified level set, all simulated on MuJoCo (default 10000)')
    p.add_argument('--seed', type=int, default=0, help='random seed (default 0)')
    p.add_argument('--json', metavar='FILE', help='write the result as JSON')
    p.add_argument('--plot', metavar='FILE', help='write a PNG: level sets against the simulated basin')
    p.set_defaults(run=run)


def simulate(p, lqr, starts):
    """Final states (B, nx) of the saturated LQR from ``starts`` on the robot's MuJoCo model."""
    xs = simulation.mujoco_closed_loop(config.resolve(p['mjcf']), lambda t, x: lqr.command(x), starts,
                                       p['settle_time'], p['control_dt'])
    return xs[-1]


def run(args) -> int:
    if args.samples < 1 or args.verify < 0:
        raise ValueError('--samples must be >= 1 and --verify >= 0')
    output_file('--json', args.json)
    output_file('--plot', args.plot)
    p = settings.configured(args.robot)
    model = problems.model_of(p)
    lqr = settings.goal_controller(model, p)
    rng = np.random.default_rng(args.seed)
    cap = roa.angle_cap(lqr)
    t0 = time.perf_counter()
    starts = roa.sample_level_set(lqr, cap, args.samples, rng)
    ok = roa.converged(lqr, simulate(p, lqr, starts), p['tolerance'])
    rho_sim = min(cap, roa.simulated_rho(lqr, starts, ok))
    t_sim = time.perf_counter() - t0
    cert = roa.certify(model, lqr, rho_max=rho_sim)
    t0 = time.perf_counter()
    inside = roa.sample_level_set(lqr, cert.rho, args.verify, rng)
    inside_ok = roa.converged(lqr, simulate(p, lqr, inside), p['tolerance']) if args.verify else np.zeros(0, bool)
    t_verify = time.perf_counter() - t0
    out = {'robot': args.robot, 'state_names': list(model.state_names), 'x_goal': lqr.x_goal.tolist(),
           'u_goal': lqr.u_goal.tolist(), 'S': lqr.S.tolist(), 'K': lqr.K.tolist(),
           'controller': 'u = clip(u_goal - K (x - x_goal), u_min, u_max), angle errors wrapped',
           'rho_certified': cert.rho, 'rho_inner': cert.rho_inner, 'rho_simulated': rho_sim,
           'rho_search_cap': cap, 'ratio_certified_to_simulated': cert.rho / rho_sim, 'method': cert.method,
           'certificate_boxes': cert.boxes, 'certificate_seconds': cert.seconds,
           'certificate_budget_spent': cert.exhausted,
           'simulated_starts': args.samples, 'simulated_seconds': t_sim,
           'verify_starts': int(args.verify), 'verify_converged': int(np.sum(inside_ok)), 'verify_seconds': t_verify,
           'settle_time': p['settle_time'], 'tolerance': p['tolerance'], 'control_dt': p['control_dt']}
    print(f'{args.robot}: rho_certified {cert.rho:.5g} ({cert.boxes} boxes, {cert.seconds:.2f} s), rho_simulated '
          f'{rho_sim:.5g} ({args.samples} MuJoCo starts, {t_sim:.1f} s), ratio {cert.rho / rho_sim:.3g}; '
          f'{int(np.sum(inside_ok))}/{args.verify} starts inside the certified set converged ({t_verify:.1f} s)')
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(out, f, indent=1)
    if args.plot:
        from ..verification.plots import plot_roa
        plot_roa(args.plot, model, lqr, starts, ok, cert.rho, rho_sim, args.robot)
    return 0 if np.all(inside_ok) else 1
