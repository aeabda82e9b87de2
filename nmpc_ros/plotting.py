"""PNG plots of trajectories (matplotlib, off-screen): positions, velocities and controls against time."""
import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the off-screen backend)


def plot_trajectory(path, t, x, u, state_names, control_names, title='', dense=None, nq=None):
    """Write a 3-panel PNG to ``path``: x[:, :nq], x[:, nq:], u against t [s], one marker per knot.

    dense: optional (t, x, u) drawn as lines (e.g. the method's own interpolation between the knots).
    nq: the number of positions (default half the states; all of them for a kinematic model).
    """
    nq = nq or len(state_names) // 2
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 8))
    panels = [(x[:, :nq], state_names[:nq], 'position'), (x[:, nq:], state_names[nq:], 'velocity'),
              (u, control_names, 'control')]
    for i, (ax, (values, names, label)) in enumerate(zip(axes, panels)):
        for j, name in enumerate(names):
            line = None
            if dense is not None:
                dv = [dense[1][:, :nq], dense[1][:, nq:], dense[2]][i]
                (line,) = ax.plot(dense[0], dv[:, j], '-', label=name)
            ax.plot(t, values[:, j], 'o', ms=3, color=line.get_color() if line else None,
                    label=None if line else name)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if names:
            ax.legend(loc='best', fontsize=8)
    axes[-1].set_xlabel('time [s]')
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
