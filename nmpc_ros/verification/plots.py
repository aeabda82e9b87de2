"""PNG plots (matplotlib, off-screen) of level sets, basins, funnels and trees in an (angle, rate) plane."""
import numpy as np

from ..plotting import pyplot


def ellipse(center, S, rho, plane, n: int = 2000) -> np.ndarray:
    """Points (n, 2) of the slice {(x − c)ᵀ S (x − c) = ρ} through c in the coordinates ``plane`` (i, j)."""
    Ss = S[np.ix_(plane, plane)]
    a = np.linspace(0, 2 * np.pi, n)
    d = np.stack([np.cos(a), np.sin(a)], axis=1)
    r = np.sqrt(rho / np.einsum('bi,ij,bj->b', d, Ss, d))
    return center[list(plane)] + d * r[:, None]


def plane_of(model):
    """The (angle, rate) plane: the last joint's position and velocity indices."""
    return (model.nq - 1, model.nx - 1)


def plot_roa(path, model, lqr, starts, ok, rho_cert, rho_sim, title):
    """Simulated starts (green converged, red not) and the certified and simulated level sets."""
    i, j, plt = *plane_of(model), pyplot()
    fig, ax = plt.subplots(figsize=(7, 5.5))
    ax.plot(starts[ok, i], starts[ok, j], '.', ms=2, color='tab:green', label='converged (MuJoCo)')
    ax.plot(starts[~ok, i], starts[~ok, j], '.', ms=2, color='tab:red', label='did not converge')
    for rho, style, name in ((rho_cert, 'b-', f'certified ρ = {rho_cert:.4g}'),
                             (rho_sim, 'k--', f'simulated ρ = {rho_sim:.4g}')):
        e = ellipse(lqr.x_goal, lqr.S, rho, (i, j))
        ax.plot(e[:, 0], e[:, 1], style, lw=1.5, label=name)
    ax.set_xlabel(f'{model.state_names[i]}'), ax.set_ylabel(f'{model.state_names[j]}')
    ax.set_title(f'{title}: region of attraction of the saturated LQR'
                 + (' (slice through the goal; starts projected)' if model.nx > 2 else ''), fontsize=9)
    ax.legend(fontsize=8, loc='upper right')
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_tree(path, model, tree, starts, ok, every: int = 40):
    """The branches (lines), funnel slices every ``every`` grid points, the goal region, verification starts."""
    i, j, plt = *plane_of(model), pyplot()
    fig, ax = plt.subplots(figsize=(8, 6))
    ax.plot(starts[ok, i], starts[ok, j], '.', ms=2, color='tab:green', alpha=0.5, label='reached the goal (MuJoCo)')
    ax.plot(starts[~ok, i], starts[~ok, j], 'x', ms=5, color='tab:red', label='failed')
    for b in tree.branches:
        (line,) = ax.plot(b.x[:, i], b.x[:, j], '-', lw=0.8)
        for k in range(0, len(b.t), every):
            e = ellipse(b.x[k], b.S[k], b.rho[k], (i, j))
            ax.plot(e[:, 0], e[:, 1], '-', lw=0.5, color=line.get_color(), alpha=0.6)
    g = tree.goal
    for turn in (-2 * np.pi, 0.0):
        c = g.x_goal.copy()
        c[i] += turn
        e = ellipse(c, g.S, tree.rho_goal, (i, j))
        ax.plot(e[:, 0], e[:, 1], 'k-', lw=1.5, label='goal region (certified)' if turn == 0 else None)
    ax.set_xlim(-np.pi - 0.5, np.pi + 0.5)
    ax.set_xlabel(model.state_names[i]), ax.set_ylabel(model.state_names[j])
    ax.set_title(f'{tree.robot}: LQR-tree, {len(tree.branches)} branches with funnels', fontsize=9)
    ax.legend(fontsize=8, loc='upper right')
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
