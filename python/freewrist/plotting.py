"""What every plot function of freewrist shares (notebook-grade figures).

Each ``plot_*`` function draws into a Figure (or the Axes) the caller gives
(``fig=`` / ``ax=``) or into a new ``matplotlib.figure.Figure``, returns the
Figure, saves it only when given a path, and never touches pyplot's state or
the caller's backend: in a notebook the returned Figure shows itself; in a
script ``fig.savefig(...)``. Without matplotlib, :func:`require_matplotlib`
raises :class:`PlottingUnavailable` (an ``ImportError``) with one clear line.
"""

from __future__ import annotations

import numpy as np

# The supervisor's modes as the shading of time plots.
MODE_COLORS = {"FREE": "#9ecae1", "LOCKED": "#d9d9d9", "ADJUSTMENT": "#fdd0a2", "FAULT": "#fb6a4a"}


class PlottingUnavailable(ImportError):
    """matplotlib is not installed (pip install 'freewrist[plots]')."""


def require_matplotlib():
    try:
        import matplotlib  # noqa: F401
        from matplotlib.figure import Figure  # noqa: F401
    except ImportError:
        raise PlottingUnavailable("figures need matplotlib: pip install 'freewrist[plots]' "
                                  "(or pip install matplotlib); the tables and JSON are written without it") from None
    import matplotlib

    return matplotlib


def new_figure(figsize, fig=None):
    """fig itself when given (a Figure or SubFigure), else a new Figure (no pyplot)."""
    require_matplotlib()
    from matplotlib.figure import Figure

    return fig if fig is not None else Figure(figsize=figsize)


def axes_figure(ax, figsize):
    """(figure, axes): ax's when given, else one Axes on a new Figure."""
    if ax is not None:
        return ax.figure, ax
    fig = new_figure(figsize)
    return fig, fig.add_subplot()


def save(fig, path, dpi=110):
    """Save when path is given (a string or Path); return the figure."""
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig


def figure_or_note(plot, data, path, command: str = "") -> bool:
    """plot(data, path) when matplotlib is there; else one line on stderr saying
    the figure was left out (the tables and JSON are written before). True if drawn."""
    import sys

    try:
        plot(data, path)
    except PlottingUnavailable as error:
        print(f"freewrist {command}: {path.name if hasattr(path, 'name') else path} not drawn: {error}".replace("  ", " "),
              file=sys.stderr)
        return False
    return True


def mode_spans(t, modes):
    """[(start, end, mode)] of the runs of equal mode over t."""
    modes = np.asarray(modes)
    if len(modes) == 0:
        return []
    change = np.flatnonzero(modes[1:] != modes[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(modes)]])
    return [(float(t[s]), float(t[min(e, len(t) - 1)]), str(modes[s])) for s, e in zip(starts, ends)]


def shade_modes(ax, t, modes, label=True):
    """Shade the FREE / LOCKED / ADJUSTMENT / FAULT spans of a time axis; returns the modes shown."""
    shown = []
    for start, end, mode in mode_spans(t, modes):
        color = MODE_COLORS.get(mode)
        if color is None:
            continue
        ax.axvspan(start, end, color=color, alpha=0.45, lw=0, zorder=0,
                   label=mode if label and mode not in shown else None)
        if mode not in shown:
            shown.append(mode)
    return shown
