"""Figures of quad meshes: edges, extraordinary points, faces coloured by quality or region.

This is the only module that imports matplotlib, and only inside functions. Edges are drawn as one
NaN-separated path and faces as one PolyCollection, so 200k quads take a couple of seconds.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadfront._files import atomic_path
from quadfront.errors import OptionError, QuadfrontError
from quadfront.quality import per_quad_scaled_jacobian
from quadfront.topology import boundary_vertex_mask, unique_edges, valence

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["extraordinary_points", "plot", "render", "save_png"]

_COLORS = (None, "quality", "region")
_EDGE_COLOR = "0.15"
_EP_COLOR = "red"
_LINE_COLOR = "#1f5fd0"
_HIGHLIGHT_COLOR = "magenta"


def plot(
    points: np.ndarray,
    quads: np.ndarray,
    *,
    ax: Axes | None = None,
    ep_mask: np.ndarray | None = None,
    color: str | None = None,
    region: np.ndarray | None = None,
    title: str | None = None,
    zoom: tuple[float, float, float, float] | None = None,
    boxes: Sequence[tuple[float, float, float, float]] | None = None,
    highlight: Sequence[int] | None = None,
    lines: np.ndarray | None = None,
) -> Axes:
    """Draw the mesh edges and extraordinary points on ``ax`` (default: the current axes).

    ``ep_mask`` (n,) bool marks the vertices drawn as red dots; by default the interior vertices
    of valence != 4. ``color`` is None (edges only), "quality" (faces by scaled Jacobian, with a
    colour bar) or "region" (faces by ``region`` id). ``zoom`` = (xmin, ymin, xmax, ymax).
    ``boxes``: windows (xmin, ymin, xmax, ymax) outlined in red and numbered 1, 2, ... (the
    places that zoom panels show, see `save_png`). ``highlight``: ids of quads outlined thick
    in magenta (e.g. the worst one). ``lines`` (k, 2): vertex pairs drawn thick in blue (the
    edges along embedded constraints).
    """
    points, quads = _checked(points, quads)
    if color not in _COLORS:
        raise OptionError(f"unknown color {color!r} (choose quality or region)")
    if color == "region":
        if region is None:
            raise OptionError("color='region' needs region ids (one per quad)")
        region = np.asarray(region).reshape(-1)
        if region.shape != (len(quads),):
            raise QuadfrontError(f"region has {region.size} ids for {len(quads)} quads")
    if ep_mask is None:
        ep_mask = extraordinary_points(points, quads)
    ep_mask = np.asarray(ep_mask, dtype=bool).reshape(-1)
    if ep_mask.shape != (len(points),):
        raise QuadfrontError(f"ep_mask has {ep_mask.size} entries for {len(points)} points")

    if ax is None:
        ax = _pyplot().gca()

    visible = _visible(points, quads, zoom)
    shown = quads[visible]
    lw = float(np.clip(20.0 / np.sqrt(max(len(shown), 1)), 0.1, 0.8))
    if color is None:
        _draw_edges(ax, points, shown, lw)
    else:
        _draw_faces(ax, points, shown, color, region[visible] if color == "region" else None, lw)

    eps = points[ep_mask]
    if zoom is not None:
        eps = eps[_inside(eps, zoom)]
    if len(eps):
        size = float(np.clip(3000.0 / max(len(shown), 1), 2.0, 36.0))  # points^2
        ax.scatter(eps[:, 0], eps[:, 1], s=size, c=_EP_COLOR, linewidths=0, zorder=3)

    ax.set_aspect("equal")
    if zoom is not None:
        xmin, ymin, xmax, ymax = zoom
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
    elif len(points):
        lo, hi = points.min(axis=0), points.max(axis=0)
        pad = 0.02 * float(max(hi - lo)) or 1.0
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
    if highlight is not None and len(highlight):
        ids = np.asarray(highlight, dtype=np.int64).reshape(-1)
        if ids.min() < 0 or ids.max() >= len(quads):
            raise QuadfrontError(f"highlight refers to quads {ids.min()}..{ids.max()} "
                                 f"but there are {len(quads)}")
        ring = points[quads[ids]][:, [0, 1, 2, 3, 0]]  # (k, 5, 2) closed outlines
        path = np.concatenate([ring, np.full((len(ids), 1, 2), np.nan)], axis=1).reshape(-1, 2)
        ax.plot(path[:, 0], path[:, 1], color=_HIGHLIGHT_COLOR, linewidth=2.0, zorder=4)
    if lines is not None and len(lines):
        seg = points[np.asarray(lines, dtype=np.int64).reshape(-1, 2)]
        path = np.concatenate([seg, np.full((len(seg), 1, 2), np.nan)], axis=1).reshape(-1, 2)
        ax.plot(path[:, 0], path[:, 1], color=_LINE_COLOR, linewidth=4 * lw + 0.6, zorder=2.5)
    for k, window in enumerate(boxes or (), start=1):
        _draw_box(ax, window, str(k) if len(boxes) > 1 else None)
    ax.set_axis_off()
    if title:
        ax.set_title(title)
    return ax


def save_png(
    path: str | os.PathLike[str],
    points: np.ndarray,
    quads: np.ndarray,
    *,
    dpi: int = 150,
    width: float = 8.0,
    zooms: Sequence[tuple[float, float, float, float]] | None = None,
    zoom_titles: Sequence[str] | None = None,
    **kw: Any,
) -> Path:
    """Write a PNG of the mesh (``width`` inches wide at ``dpi``) atomically; return the path.

    Keyword arguments go to :func:`plot`. ``zooms``: windows (xmin, ymin, xmax, ymax) shown
    magnified in panels to the right of the whole mesh (stacked, one per window, titled by
    ``zoom_titles``); each window is outlined and numbered on the main view.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise QuadfrontError(f"cannot write '{path}': directory '{path.parent}' does not exist")
    fig = _figure(points, quads, dpi, width, zooms, zoom_titles, kw)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return path


def render(points: np.ndarray, quads: np.ndarray, *, fmt: str = "png", dpi: int = 100,
           width: float = 6.0, **kw: Any) -> bytes:
    """The figure of :func:`save_png` as bytes of ``fmt`` ("png" or "svg"), nothing written."""
    import io

    import matplotlib

    if fmt not in ("png", "svg"):
        raise OptionError(f"unknown figure format {fmt!r} (choose png or svg)")
    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "quadfront"}):
        _figure(points, quads, dpi, width, None, None, kw).savefig(
            buf, format=fmt, dpi=dpi, metadata={"Date": None} if fmt == "svg" else None)
    return buf.getvalue()


def _figure(points: np.ndarray, quads: np.ndarray, dpi: int, width: float,
            zooms: Sequence[tuple] | None, zoom_titles: Sequence[str] | None,
            kw: dict[str, Any]) -> Any:
    """The matplotlib Figure (Agg canvas, no pyplot) that save_png and render draw."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    points, quads = _checked(points, quads)
    zoom = kw.get("zoom")
    if zoom is not None:
        aspect = (zoom[3] - zoom[1]) / max(zoom[2] - zoom[0], 1e-300)
    elif len(points):
        extent = np.ptp(points, axis=0)
        aspect = float(extent[1] / extent[0]) if extent[0] > 0 else 1.0
    else:
        aspect = 1.0
    height = float(np.clip(width * aspect, 0.3 * width, 1.5 * width))
    if kw.get("color") == "quality":
        width *= 1.15  # room for the colour bar
    if kw.get("title"):
        height += 0.4 * (kw["title"].count("\n") + 1)

    if zooms:
        return _zoom_figure(points, quads, zooms, zoom_titles, width, height, dpi, kw)
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    plot(points, quads, ax=ax, **kw)
    fig.tight_layout(pad=0.3)
    return fig


ZOOM_SHARE = 0.36
"""Share of the figure width given to the column of zoom panels of a tall mesh (`save_png`)."""
WIDE = 0.75
"""A mesh whose height / width is below this gets its zoom panels in a row underneath."""


def _zoom_figure(points: np.ndarray, quads: np.ndarray, zooms: Sequence[tuple], titles:
                 Sequence[str] | None, width: float, height: float, dpi: int,
                 kw: dict[str, Any]) -> Any:
    """The whole mesh (windows outlined) and one magnified panel per window.

    Panels go in a column to the right of a tall or square mesh, in a row under a wide one.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    zooms = [tuple(float(v) for v in z) for z in zooms]
    for z in zooms:
        if len(z) != 4 or not (z[2] > z[0] and z[3] > z[1]):
            raise QuadfrontError(f"a zoom window must be (xmin, ymin, xmax, ymax), got {z}")
    titles = list(titles or [])
    if len(titles) > len(zooms):
        raise QuadfrontError(f"{len(titles)} zoom titles for {len(zooms)} zoom windows")
    n = len(zooms)
    panel_aspect = max((z[3] - z[1]) / (z[2] - z[0]) for z in zooms)
    title_h = 0.45  # inches for a panel's title
    top = 0.5 if kw.get("title") else 0.0  # inches for the figure's title
    if kw.get("title"):
        height -= 0.4  # save_png's allowance for an axes title; the figure's is ``top``
    if height / width < WIDE:  # a row of panels under the mesh
        panel_w = width / n
        panel_h = panel_aspect * panel_w + title_h
        fig_h = height + panel_h + top
        fig = Figure(figsize=(width, fig_h), dpi=dpi)
        grid = fig.add_gridspec(2, n, height_ratios=(height, panel_h))
        main, cells = grid[0, :], [grid[1, k] for k in range(n)]
    else:  # a column of panels right of the mesh
        side = ZOOM_SHARE * width
        main_h = height * (width - side) / width
        panel_h = panel_aspect * side + title_h
        fig_h = max(main_h, n * panel_h) + top
        fig = Figure(figsize=(width, fig_h), dpi=dpi)
        grid = fig.add_gridspec(n, 2, width_ratios=(width - side, side))
        main, cells = grid[:, 0], [grid[k, 1] for k in range(n)]
    FigureCanvasAgg(fig)
    panel_kw = {k: v for k, v in kw.items() if k not in ("title", "zoom")}
    plot(points, quads, ax=fig.add_subplot(main), boxes=zooms, zoom=kw.get("zoom"), **panel_kw)
    if kw.get("title"):
        fig.suptitle(kw["title"], y=1.0 - 0.1 / fig_h, va="top")
    for k, (z, cell) in enumerate(zip(zooms, cells)):
        label = titles[k] if k < len(titles) else ""
        if n > 1:
            label = f"({k + 1}) {label}".strip()
        ax = fig.add_subplot(cell)
        plot(points, quads, ax=ax, zoom=z, title=label or None, **panel_kw)
        _draw_box(ax, z, None)
    fig.tight_layout(pad=0.3, rect=(0.0, 0.0, 1.0, 1.0 - top / fig_h))
    return fig


def _draw_box(ax: Axes, window: Sequence[float], label: str | None) -> None:
    """Outline ``window`` (xmin, ymin, xmax, ymax) in red, with ``label`` at its top left."""
    from matplotlib.patches import Rectangle

    xmin, ymin, xmax, ymax = (float(v) for v in window)
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False,
                           edgecolor=_EP_COLOR, linewidth=1.2, zorder=4))
    if label:
        ax.annotate(label, (xmin, ymax), xytext=(2, -2), textcoords="offset points",
                    ha="left", va="top", color=_EP_COLOR, fontsize=9, fontweight="bold",
                    zorder=5)


def extraordinary_points(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Bool (n,): interior vertices whose valence (edges at the vertex) is not 4."""
    val = valence(quads, len(points))
    return (val > 0) & ~boundary_vertex_mask(quads, len(points)) & (val != 4)


def _checked(points: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(points, dtype=np.float64)
    quads = np.asarray(quads, dtype=np.int64).reshape(-1, 4)
    if points.ndim != 2 or points.shape[1] != 2:
        raise QuadfrontError(f"points must have shape (n, 2), got {points.shape}")
    if quads.size and (quads.min() < 0 or quads.max() >= len(points)):
        raise QuadfrontError(
            f"quads refer to vertices {quads.min()}..{quads.max()} but there are {len(points)}"
        )
    return points, quads


def _visible(points: np.ndarray, quads: np.ndarray, zoom: tuple | None) -> np.ndarray:
    """Bool (m,): quads whose bounding box meets the zoom window (all when there is none)."""
    if zoom is None or not len(quads):
        return np.ones(len(quads), dtype=bool)
    xmin, ymin, xmax, ymax = zoom
    corners = points[quads]
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    return (hi[:, 0] >= xmin) & (lo[:, 0] <= xmax) & (hi[:, 1] >= ymin) & (lo[:, 1] <= ymax)


def _inside(xy: np.ndarray, zoom: tuple) -> np.ndarray:
    xmin, ymin, xmax, ymax = zoom
    return (xy[:, 0] >= xmin) & (xy[:, 0] <= xmax) & (xy[:, 1] >= ymin) & (xy[:, 1] <= ymax)


def _draw_edges(ax: Axes, points: np.ndarray, quads: np.ndarray, lw: float) -> None:
    """All distinct edges as one NaN-separated line: far faster than a LineCollection."""
    edges, _ = unique_edges(quads, len(points))
    path = np.full((len(edges), 3, 2), np.nan)
    path[:, :2] = points[edges]
    path = path.reshape(-1, 2)
    ax.plot(path[:, 0], path[:, 1], color=_EDGE_COLOR, linewidth=lw, solid_capstyle="butt")


def _draw_faces(
    ax: Axes,
    points: np.ndarray,
    quads: np.ndarray,
    color: str,
    region: np.ndarray | None,
    lw: float,
) -> None:
    import matplotlib
    from matplotlib.collections import PolyCollection

    faces = PolyCollection(points[quads], edgecolors=_EDGE_COLOR, linewidths=lw)
    if color == "quality":
        sj = per_quad_scaled_jacobian(points, quads)
        faces.set_array(sj)
        faces.set_cmap("viridis")
        faces.set_clim(min(0.0, float(sj.min())) if len(sj) else 0.0, 1.0)
        ax.add_collection(faces)
        ax.figure.colorbar(faces, ax=ax, label="scaled Jacobian", shrink=0.8)
    else:
        palette = matplotlib.colormaps["tab10"]
        faces.set_facecolor(palette(np.mod(region, 10), alpha=0.55))
        ax.add_collection(faces)


def _pyplot() -> Any:
    """matplotlib.pyplot, on the Agg backend when there is no display and no choice was made."""
    import matplotlib

    headless = sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    )
    if headless and "MPLBACKEND" not in os.environ and "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


