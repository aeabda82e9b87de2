"""PNG plots (matplotlib, off-screen) of level sets, basins, funnels and trees in an (angle, rate) plane."""
import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def ellipse(center, S, rho, plane, n: int = 200) -> np.ndarray:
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
    i, j = plane_of(model)
    fig, ax = plt.subplots(figsize=(7, 5.5))
    ax.plot(starts[ok, i], starts[ok, j], '.', ms=2, color='tab:green', label='converged (MuJoCo)')
    ax.plot(starts[~ok, i], starts[~ok, j], '.', ms=2, color='tab:red', label='did not converge')
    for rho, style, name in ((rho_cert, 'b-', f'certified ρ = {rho_cert:.4g}'), (rho_sim, 'k--', f'simulated ρ = {rho_sim:.4g}')):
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
