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


def plot_scene_3d(W=None, T=None, rings=(), centres=None, probe_every: int = 0, title: str = "", ax=None,
                  path=None, zoom_mm: float = 15.0, targets=None):
    """The session's scene in 3-D (base frame, mm): W's path (green), T's (red),
    the probe at every probe_every-th sample (grey), the tissue rings (pink
    loops; [(name, (n, 3) points in m)]), the rotation centres (blue), the
    tip's targets ((n, 3), m; black crosses): the same
    scene as freewrist view's Rerun recording and the MCAP log's 3-D panel.
    Without ax: two panels, (a) the whole probe and (b) a zoom (at least
    +-zoom_mm) on the tip's path and the rings near it, where the millimetres
    move. With a
    3-D ax: the whole scene on it. Returns the Figure (saved to path when given)."""
    require_matplotlib()
    if ax is not None:
        _draw_scene(ax, W, T, rings, centres, probe_every, None, legend=True, targets=targets)
        if title:
            ax.set_title(title, fontsize=10)
        return save(ax.figure, path)
    fig = new_figure((13, 6.2))
    whole = fig.add_subplot(1, 2, 1, projection="3d")
    near = fig.add_subplot(1, 2, 2, projection="3d")
    _draw_scene(whole, W, T, rings, centres, probe_every, None, legend=True, targets=targets)
    window = _zoom_window(T, rings, zoom_mm)
    _draw_scene(near, W, T, rings, centres, probe_every, window, legend=False, targets=targets)
    whole.set_title("(a) the whole probe", fontsize=10)
    if window is not None:
        near.set_title(f"(b) around the tip's path and the rings near it (+-{window[1]:.0f} mm)", fontsize=10)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return save(fig, path)


def _bounds(points):
    """Centre and half-extent (mm) of the finite points' bounding box (NaN rows: gaps in a path)."""
    P = np.vstack(points)
    P = P[np.all(np.isfinite(P), axis=1)]
    if not len(P):
        return None, 0.0
    lo, hi = P.min(axis=0), P.max(axis=0)
    return (lo + hi) / 2, float(np.max(hi - lo)) / 2


def _zoom_window(T, rings, zoom_mm):
    """(centre, half) in mm of the zoom: the tip's path and the rings within reach of it (a ring
    10 cm behind the tip, as on a phantom, would leave the path a dot), at least +-zoom_mm."""
    focus = [np.asarray(T, float) * 1e3] if T is not None else []
    centre, half = _bounds(focus) if focus else (None, 0.0)
    reach = 2.0 * max(zoom_mm, 1.1 * half)
    for _, loop in rings:
        loop = np.asarray(loop, float) * 1e3
        if centre is None or np.linalg.norm(loop.mean(axis=0) - centre) <= reach:
            focus.append(loop)
    if not focus:
        return None
    centre, half = _bounds(focus)
    return (centre, max(zoom_mm, 1.1 * half)) if centre is not None else None


def _draw_scene(ax, W, T, rings, centres, probe_every, window, legend, targets=None):
    W0, T0 = W, T

    def clip(P):  # matplotlib's 3-D axes do not clip: points outside the window break the line
        if window is None:
            return P
        P = np.array(P, float)
        P[np.any(np.abs(P - window[0]) > window[1], axis=1)] = np.nan
        return P

    points = []
    if W is not None:
        W = clip(np.asarray(W, float) * 1e3)
        ax.plot(W[:, 0], W[:, 1], W[:, 2], color="tab:green", lw=1.2, label="W")
        points.append(W)
    if T is not None:
        T = clip(np.asarray(T, float) * 1e3)
        ax.plot(T[:, 0], T[:, 1], T[:, 2], color="tab:red", lw=1.2, label="T")
        points.append(T)
    if probe_every and W is not None and T is not None:
        Wm, Tm = np.asarray(W0, float) * 1e3, np.asarray(T0, float) * 1e3
        for k in range(0, len(Wm), probe_every):
            segment = clip(np.linspace(Wm[k], Tm[k], 60))
            ax.plot(segment[:, 0], segment[:, 1], segment[:, 2], color="0.6", lw=0.8, alpha=0.7,
                    label="probe" if k == 0 else None)
    for i, (name, loop) in enumerate(rings):
        loop = np.vstack([loop, loop[:1]]) * 1e3
        shown = clip(loop)
        if not np.isfinite(shown).any():
            continue
        ax.plot(shown[:, 0], shown[:, 1], shown[:, 2], color="#d9738c", lw=1.5,
                label="tissue rings" if i == 0 else None)
        label_at = shown[np.flatnonzero(np.isfinite(shown[:, 0]))[len(np.flatnonzero(np.isfinite(shown[:, 0]))) // 4]]
        ax.text(*label_at, name, fontsize=7, color="#a0405c")
        points.append(loop)
    if centres is not None:
        c = np.asarray(centres, float)
        c = c[np.all(np.isfinite(c), axis=1)] * 1e3
        if window is not None:
            c = c[np.all(np.abs(c - window[0]) <= window[1], axis=1)]
        if len(c):
            ax.scatter(c[:, 0], c[:, 1], c[:, 2], color="tab:blue", s=4, label="rotation centre")
            points.append(c)
    if targets is not None:
        g = np.asarray(targets, float).reshape(-1, 3)
        g = g[np.all(np.isfinite(g), axis=1)] * 1e3
        if window is not None:
            g = g[np.all(np.abs(g - window[0]) <= window[1], axis=1)]
        if len(g):
            ax.scatter(g[:, 0], g[:, 1], g[:, 2], color="black", marker="x", s=24, label="targets")
            points.append(g)
    if window is not None:
        centre, half = window
    elif points:
        allp = np.vstack(points)
        lo, hi = np.nanmin(allp, axis=0), np.nanmax(allp, axis=0)
        centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 5.0)
    else:
        centre = None
    if centre is not None:
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    if legend:
        ax.legend(fontsize=7, loc="upper left")
