"""New figures without pyplot where it is not in use, and the PNG files of the commands.

A command that only writes PNG files needs neither pyplot's import nor its figure manager: a bare
:class:`matplotlib.figure.Figure` on an Agg canvas draws the same pixels.  Where pyplot is in use
(imported before the figures are drawn: a notebook's ``%matplotlib inline``, a script that shows
them), figures are pyplot's, so that they are shown and managed as before.  matplotlib itself is
imported by the first figure, not by this module.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

__all__ = ["new_figure", "new_subplots", "close_figure", "save_png", "title", "legend", "free_corner",
           "PNG_OPTIONS", "PNG_DPI"]

#: PNG compression of :func:`save_png`: zlib level 1 writes several times faster than the default 6,
#: and the files are only somewhat larger (the figures are lines and flat colours)
PNG_OPTIONS = {"compress_level": 1}
#: Resolution of the PNG files (dots per inch).
PNG_DPI = 110


def _pyplot_in_use() -> bool:
    return "matplotlib.pyplot" in sys.modules


def new_figure(**kwargs):
    """A new figure: pyplot's if pyplot is imported, else a bare Figure on an Agg canvas.

    Parameters
    ----------
    **kwargs
        Passed to :class:`matplotlib.figure.Figure` (``figsize``, ``dpi``...).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if _pyplot_in_use():
        import matplotlib.pyplot as plt
        return plt.figure(**kwargs)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def new_subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple, **kwargs):
    """``plt.subplots`` through :func:`new_figure`.

    Parameters
    ----------
    nrows, ncols : int
        The grid of axes.
    figsize : (float, float)
        Width and height (in).
    **kwargs
        As :meth:`matplotlib.figure.Figure.subplots`'s: ``sharex``, ``squeeze``, ``gridspec_kw``...

    Returns
    -------
    (Figure, Axes or ndarray of Axes)
    """
    fig = new_figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def close_figure(fig) -> None:
    """Release a figure of :func:`new_figure` (pyplot keeps its own until closed; a bare one needs nothing).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    """
    if _pyplot_in_use():
        import matplotlib.pyplot as plt
        plt.close(fig)


def save_png(fig, path: str | Path, dpi: int = PNG_DPI) -> Path:
    """Write ``fig`` as a PNG file with the fast compression of :data:`PNG_OPTIONS`, its 2-D axes
    ticking only inside their limits (:func:`ticks_in_view`: the same picture).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
    dpi : int
        Resolution (dots per inch).

    Returns
    -------
    Path
    """
    for ax in fig.axes:
        ticks_in_view(ax)
    fig.savefig(path, dpi=dpi, format="png", pil_kwargs=PNG_OPTIONS)
    return Path(path)


def ticks_in_view(ax) -> None:
    """Make the major tick locators of a 2-D ``ax`` (a matplotlib Axes) return only the ticks inside
    the axis limits.

    matplotlib's locators return a tick beyond each end too, and the axis makes a tick object
    (two lines, two labels, a grid line) for each, then draws only those inside: a quarter of the
    tick objects of a figure of small axes (64 instead of 88 in a run's ``platform.png``), and making
    them is a large part of the time to draw one.
    3-D axes are left as they are (their axes tick on their own).
    """
    if getattr(ax, "name", "") == "3d":
        return
    for axis in (ax.xaxis, ax.yaxis):
        base = axis.get_major_locator()
        if not getattr(base, "in_view_only", False):
            axis.set_major_locator(_in_view(base))


_IN_VIEW = []  # the locator class, made on first use: this module imports no matplotlib


def _in_view(base):
    """``base``'s ticks inside the axis's view interval, as a :class:`matplotlib.ticker.Locator`."""
    if not _IN_VIEW:
        from matplotlib.ticker import Locator

        class InView(Locator):
            in_view_only = True

            def __init__(self, base):
                self.base = base

            def set_axis(self, axis):
                super().set_axis(axis)
                self.base.set_axis(axis)

            def __call__(self):
                locs = np.asarray(self.base(), dtype=float)
                lo, hi = sorted(self.axis.get_view_interval())
                slack = 1e-10 * max(abs(lo), abs(hi), hi - lo)  # as close as the axis draws them
                return locs[(locs >= lo - slack) & (locs <= hi + slack)]

            def tick_values(self, vmin, vmax):
                return self.base.tick_values(vmin, vmax)

            def nonsingular(self, v0, v1):
                return self.base.nonsingular(v0, v1)

            def view_limits(self, vmin, vmax):
                return self.base.view_limits(vmin, vmax)

        _IN_VIEW.append(InView)
    return _IN_VIEW[0](base)


def title(ax, text: str, **kwargs):
    """``ax.set_title(text)`` at the top of the axes, where matplotlib's automatic place puts it when no
    tick labels are on top (none of these figures has any): that search measures the y tick labels
    once more at every draw, a third of the time to draw a figure of small axes.

    Parameters
    ----------
    ax : matplotlib Axes
    text : str
    **kwargs
        As :meth:`matplotlib.axes.Axes.set_title`'s; ``y`` (axes fraction, default 1) places it higher.

    Returns
    -------
    matplotlib.text.Text
    """
    return ax.set_title(text, **{"y": 1.0, **kwargs})


#: Legend places :func:`free_corner` chooses from, with the corner of the axes (fractions) each is in.
CORNERS = {"upper right": (1.0, 1.0), "upper left": (0.0, 1.0), "lower left": (0.0, 0.0), "lower right": (1.0, 0.0)}


def free_corner(ax, size: tuple = (0.45, 0.4)) -> str:
    """The corner of ``ax`` that the fewest points of its lines (and patch outlines) fall in, as a legend ``loc``.

    What ``loc="best"`` aims at, from the line vertices and the corner boxes (``size``: width and
    height in axes fractions) in one numpy count, instead of matplotlib's search at draw time,
    which tests every segment of every line against a grid of candidate boxes (a tenth of the
    time to draw a run's figures).  Ties go to the first of :data:`CORNERS`.

    Parameters
    ----------
    ax : matplotlib Axes (2-D)
    size : (float, float)
        Width and height of a corner box, in fractions of the axes.

    Returns
    -------
    str
        One of the keys of :data:`CORNERS`.
    """
    ax.get_xlim(), ax.get_ylim()  # the limits autoscaled to every artist so far
    # each line's points in axes fractions, through its own transform: the axes' scales (a log axis
    # counts by decades), and axes fractions already for the x of an axhline
    lines = [(ln.get_transform() - ax.transAxes).transform(ln.get_xydata()) for ln in ax.get_lines()]
    # and the outlines of patches (a plan's obstacles); filled backgrounds (contours) are not counted
    lines += [(p.get_transform() - ax.transAxes).transform(p.get_path().vertices) for p in ax.patches]
    frac = np.concatenate(lines) if lines else np.empty((0, 2))
    frac = frac[np.isfinite(frac).all(axis=1)]
    if not len(frac):
        return next(iter(CORNERS))
    w, h = size
    counts = {loc: int(np.count_nonzero((np.abs(frac[:, 0] - cx) <= w) & (np.abs(frac[:, 1] - cy) <= h)))
              for loc, (cx, cy) in CORNERS.items()}
    return min(counts, key=counts.get)


def legend(ax, **kwargs):
    """``ax.legend(**kwargs)`` in the corner with the fewest line points (:func:`free_corner`).

    Parameters
    ----------
    ax : matplotlib Axes (2-D)
    **kwargs
        As :meth:`matplotlib.axes.Axes.legend`'s, but ``loc``.

    Returns
    -------
    matplotlib.legend.Legend
    """
    return ax.legend(loc=free_corner(ax), **kwargs)
