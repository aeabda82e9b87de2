"""PNG plots of trajectories (matplotlib, off-screen): positions, velocities and controls against time."""


def pyplot():
    """matplotlib.pyplot on the off-screen backend, imported at the first plot (about 0.5-1 s: a command
    that draws nothing, e.g. nmpc-ros --help, does not pay it)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def plot_trajectory(path, t, x, u, state_names, control_names, title='', dense=None, nq=None):
    """Write a PNG to ``path``: panels of x[:, :nq], x[:, nq:], u against t [s], one marker per knot (a
    kinematic model, nq = all states, has no velocity panel).

    dense: optional (t, x, u) drawn as lines (e.g. the method's own interpolation between the knots).
    nq: the number of positions (default half the states; all of them for a kinematic model).
    """
    plt = pyplot()
    nq = nq or len(state_names) // 2
    panels = [(columns, names, label) for columns, names, label in (
        (slice(0, nq), state_names[:nq], 'position'), (slice(nq, None), state_names[nq:], 'velocity'),
        (None, control_names, 'control')) if len(names)]

    def part(xs, us, columns):   # a panel's values: those state columns, or the controls (None)
        return us if columns is None else xs[:, columns]

    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(8, 8 * len(panels) / 3), squeeze=False)
    axes = axes[:, 0]
    for ax, (columns, names, label) in zip(axes, panels):
        values = part(x, u, columns)
        for j, name in enumerate(names):
            line = None
            if dense is not None:
                (line,) = ax.plot(dense[0], part(dense[1], dense[2], columns)[:, j], '-', label=name)
            ax.plot(t, values[:, j], 'o', ms=3, color=line.get_color() if line else None,
                    label=None if line else name)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    axes[-1].set_xlabel('time [s]')
    axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
