"""SVG drawings (through svgelements) read into conformal regions.

Read: <path>, <rect> (rounded corners too), <circle>, <ellipse>, <polygon>, and <polyline>
when its last point is its first, with every transform (and <use>) applied. Lines, Bezier
curves and elliptic arcs are flattened into chords within the flattening tolerance
(`quadfront.drawings`: ``FLATTEN_RTOL`` times the drawing's diagonal): Beziers by halving
until their control points are within it of the chord, arcs on a grid of parameter steps
sized by the larger radius. The y axis is flipped (y up, ``height - y``), so the mesh looks
like the drawing; coordinates are in px (svgelements resolves the viewBox and units).

A filled shape's subpaths make its area by its ``fill-rule``: ``nonzero`` (the default: a
subpath turning the other way inside another one is a hole) or ``evenodd`` (every nested
subpath toggles). Shapes with ``fill="none"`` are outlines: together they nest like the loops
of a DXF drawing (even depth filled, odd depth a hole). Shapes painted later lie on top:
where they overlap earlier ones they keep the common area and the earlier ones take it as a
hole, so overlapping shapes become conformal regions; a white shape drawn over others cuts
them (the page shows through) and is no region itself. Stroke widths are ignored. Open
lines (<line>, open <polyline>, open subpaths of outlines) lying in a region are embedded
constraints (``quadfront.embed``), named by their id. Elements not read (<text>, <image>,
open lines outside every region, ...) are named in one `quadfront.drawings.DrawingWarning`.
"""
from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from quadfront import drawings_common as dr
from quadfront.errors import DomainError

__all__ = ["read_svg"]

_SILENT = ("SVG", "Group", "Use", "Title", "Desc", "Pattern", "ClipPath", "Marker", "Mask",
           "Defs", "Style", "Metadata")
_SILENT_TAGS = ("switch", "symbol", "marker", "metadata", "defs", "style", "title", "desc",
                "a", "lineargradient", "radialgradient", "stop", "filter", "clippath", "mask",
                "pattern", "script")
_WHITE = ("#ffffff", "#fff")


def read_svg(path: Path, tolerance: float | None = None) -> dr.Drawing:
    svgelements = dr.require("svgelements", ".svg")
    try:
        # not reified: svgelements' reified arcs leave their ellipse under a skew, so every
        # point is mapped by the element's transform here (arcs sampled before, Beziers after)
        svg = svgelements.SVG.parse(str(path), reify=False)
    except OSError as exc:
        raise DomainError(f"cannot read {path}: {exc.strerror or exc}") from None
    except Exception as exc:  # noqa: BLE001 (the XML parser's errors: one line, no traceback)
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise DomainError(f"malformed SVG in {path}: {first}") from None
    skipped: Counter = Counter()
    opens: list = []
    shapes = _shapes(svg, svgelements, skipped, opens)
    if not shapes:
        dr.warn_skipped(str(path), skipped)
        raise DomainError(f"{path} holds no shape to mesh (path, rect, circle, ellipse, "
                          "polygon or closed polyline)")
    boxes = np.array([s[1].bbox() for s in shapes if s[1].bbox() is not None], dtype=np.float64)
    if not len(boxes) or not np.isfinite(boxes).all():
        raise DomainError(f"{path} holds no shape with an extent")
    lo, hi = boxes[:, :2].min(axis=0), boxes[:, 2:].max(axis=0)
    flat_tol, _ = dr.tolerances(lo, hi, tolerance, str(path))
    height = _height(svg, hi)

    area_tol = dr.SLIVER_RTOL * float(np.prod(hi - lo) or np.hypot(*(hi - lo)) ** 2)
    try:
        lines: list = []
        regions = _regions(svgelements, shapes, flat_tol, height, area_tol, skipped, lines)
    except shapely.errors.GEOSException as exc:
        raise DomainError(f"cannot make regions of the shapes in {path}: {exc}") from None
    for label, e in opens:   # <line> and open <polyline>: straight segments
        xy = np.array([_xy(p) for p in e.points]) if hasattr(e, "points") else np.array(
            [[float(e.x1), float(e.y1)], [float(e.x2), float(e.y2)]])
        m = e.transform
        xy = xy @ np.array([[m.a, m.b], [m.c, m.d]]) + np.array([m.e, m.f])
        lines.append((label, np.column_stack([xy[:, 0], height - xy[:, 1]])))
    embedded, outside = dr.embedded(lines, regions, flat_tol)
    if outside:
        skipped["open lines outside every region"] += outside
    dr.warn_skipped(str(path), skipped)
    return dr.to_drawing(regions, "px", str(path), embedded)


def _regions(se: Any, shapes: list[tuple[str, Any, bool]], flat_tol: float, height: float,
             area_tol: float, skipped: Counter, lines: list) -> list[tuple[str, Any]]:
    """The conformal regions of the shapes, in painting order (see the module doc); the open
    subpaths of outlines go into ``lines`` as (label, points)."""
    items, outlines = [], []
    for label, shape, filled in shapes:
        opens: list = []
        loops, _ = _loops(se, shape, flat_tol, height, close_open=filled, opens=opens)
        if not filled:
            outlines += loops
            lines += [(_name(label), xy) for xy in opens]
            continue
        rule = str(shape.values.get("fill-rule", "nonzero")).strip().lower()
        faces = dr.filled_area(loops, "evenodd" if rule == "evenodd" else "nonzero")
        white = str(shape.fill.hex).lower() in _WHITE
        items += [(label, f, white) for f in faces if f.area > area_tol]
    if outlines:
        polys = dr.faces([np.vstack([a, a[:1]]) for a in outlines])
        depth = dr.nesting_depth(polys)
        items = [("outlines", f, False) for f, d in zip(polys, depth.tolist())
                 if d % 2 == 0 and f.area > area_tol] + items
    return dr.resolve_overlaps(_erasers(items)[::-1], area_tol)[::-1]


def _shapes(svg: Any, se: Any, skipped: Counter, opens: list) -> list[tuple[str, Any, bool]]:
    """(label, shape, filled) of the shapes read, in painting order; the rest counted, but
    <line> and open <polyline> elements go into ``opens`` as (name, element)."""
    out = []
    counts: Counter = Counter()
    for e in svg.elements():
        kind = type(e).__name__
        if kind in _SILENT or not isinstance(e, se.SVGElement):
            continue
        if type(e) is se.SVGElement:   # a tag svgelements does not model
            tag = str(e.values.get("tag", ""))
            if not tag.startswith("{") and tag.lower() not in _SILENT_TAGS:
                skipped[f"<{tag}>"] += 1   # (editors' own namespaced tags are not drawings)
            continue
        if isinstance(e, se.SimpleLine) and _visible(e):
            opens.append((_name(f"<line> {getattr(e, 'id', None) or len(opens)}"), e))
            continue
        if not isinstance(e, se.Shape):
            skipped[f"<{_tag(e)}>"] += 1
            continue
        if isinstance(e, se.Polyline) and not isinstance(e, se.Polygon):
            pts = list(e.points)
            if len(pts) < 3 or pts[0] != pts[-1]:
                if _visible(e) and len(pts) >= 2:
                    opens.append((_name(f"<polyline> {getattr(e, 'id', None) or len(opens)}"),
                                  e))
                continue
        if str(e.values.get("visibility", "visible")) == "hidden" or \
                str(e.values.get("display", "inline")) == "none":
            skipped[f"hidden <{_tag(e)}>"] += 1
            continue
        tag = _tag(e)
        counts[tag] += 1
        label = f"<{tag}> {e.id}" if getattr(e, "id", None) else f"<{tag}> {counts[tag] - 1}"
        filled = e.fill is not None and e.fill.value is not None and \
            float(e.values.get("fill-opacity", 1.0) or 0.0) > 0.0
        out.append((label, e, filled))
    return out


def _visible(e: Any) -> bool:
    return str(e.values.get("visibility", "visible")) != "hidden" and \
        str(e.values.get("display", "inline")) != "none"


def _name(label: str) -> str:
    """A constraint's name from an element's label: its id, else the tag and a number."""
    tag, _, rest = label.partition(" ")
    return rest if rest and not rest.isdigit() else f"{tag.strip('<>')}_{rest or 0}"


def _tag(e: Any) -> str:
    name = type(e).__name__
    return {"SimpleLine": "line", "Polyline": "polyline", "Polygon": "polygon",
            "Rect": "rect", "Circle": "circle", "Ellipse": "ellipse", "Path": "path",
            "Text": "text", "Image": "image"}.get(name, name.lower())


def _height(svg: Any, hi: np.ndarray) -> float:
    """The y about which the drawing is flipped: the viewport's height, else the drawing's."""
    h = getattr(svg, "height", None)
    try:
        h = float(h)
    except (TypeError, ValueError):
        h = None
    return h if h is not None and math.isfinite(h) and h > 0 else float(hi[1])


def _loops(se: Any, shape: Any, tol: float, height: float, close_open: bool,
           opens: list | None = None) -> tuple[list[np.ndarray], int]:
    """The shape's subpaths as open (n, 2) rings (y flipped), and the count of open ones (their
    points, y flipped, go into ``opens``)."""
    loops: list[np.ndarray] = []
    open_paths: list[np.ndarray] = []
    n_open = 0
    current: list[np.ndarray] = []
    closed = False

    def finish() -> None:
        nonlocal n_open
        if len(current) >= 3:
            ring = np.array(current)
            if closed or close_open:
                if np.array_equal(ring[0], ring[-1]):
                    ring = ring[:-1]
                if len(ring) >= 3:
                    loops.append(ring)
            else:
                n_open += 1
                open_paths.append(np.array(current))
        elif current and not closed and len(current) == 2:
            n_open += 1
            open_paths.append(np.array(current))

    m = shape.transform
    lin = np.array([[m.a, m.c], [m.b, m.d]], dtype=np.float64)
    shift = np.array([m.e, m.f], dtype=np.float64)
    stretch = float(np.linalg.norm(lin, 2)) or 1.0

    def g(p: Any) -> np.ndarray:
        return lin @ _xy(p) + shift

    for seg in se.Path(shape).segments(transformed=False):
        if isinstance(seg, se.Move):
            finish()
            current, closed = [g(seg.end)], False
            continue
        if not current:
            current = [g(seg.start)]
        if isinstance(seg, se.Close):
            closed = True
            continue
        if isinstance(seg, se.Arc):
            local = _arc_points(seg, tol / stretch)
            current += list(local @ lin.T + shift)
            current[-1] = g(seg.end)
        else:
            current += _segment_points(se, seg, g, tol)
    finish()
    if opens is not None:
        opens += [np.column_stack([r[:, 0], height - r[:, 1]]) for r in open_paths]
    return [np.column_stack([r[:, 0], height - r[:, 1]]) for r in loops], n_open


def _xy(p: Any) -> np.ndarray:
    return np.array([float(p[0]), float(p[1])])


def _segment_points(se: Any, seg: Any, g: Any, tol: float) -> list[np.ndarray]:
    """Points after the start of a line or Bezier (control points mapped by ``g``), within
    ``tol`` of it (Beziers are affine-invariant: flattened where they are drawn)."""
    if isinstance(seg, se.CubicBezier):
        ctrl = np.array([g(seg.start), g(seg.control1), g(seg.control2), g(seg.end)])
        return dr.cubic_points(ctrl, tol)
    if isinstance(seg, se.QuadraticBezier):
        p0, c, p1 = g(seg.start), g(seg.control), g(seg.end)
        ctrl = np.array([p0, p0 + 2.0 / 3.0 * (c - p0), p1 + 2.0 / 3.0 * (c - p1), p1])
        return dr.cubic_points(ctrl, tol)
    return [g(seg.end)]  # Line (and any other straight segment)


def _arc_points(seg: Any, tol: float) -> np.ndarray:
    """Points after the start of an elliptic arc, in its own coordinates, within ``tol``.

    Sampled at the parameters ``2 pi k / N`` of its ellipse (``N`` from the larger radius),
    so an arc drawn the other way round, or in pieces, by a neighbouring shape gets the same
    vertices.
    """
    rx, ry = abs(float(seg.rx or 0.0)), abs(float(seg.ry or 0.0))
    sweep = float(seg.sweep or 0.0)
    end = _xy(seg.end)
    if min(rx, ry) == 0.0 or abs(sweep) < 1e-12:
        return np.array([end])
    t = dr.grid_angles(float(seg.get_start_t()), sweep, dr.circle_divisions(max(rx, ry), tol))
    rot = float(seg.get_rotation())
    c = _xy(seg.center)
    cos_r, sin_r = math.cos(rot), math.sin(rot)
    x = c[0] + rx * np.cos(t) * cos_r - ry * np.sin(t) * sin_r
    y = c[1] + rx * np.cos(t) * sin_r + ry * np.sin(t) * cos_r
    return np.vstack([np.column_stack([x, y]), end])


def _erasers(items: list[tuple[str, Any, bool]]) -> list[tuple[str, Any, bool]]:
    """``(label, face, shown)`` in painting order: a white face over painted ones only cuts."""
    shown = [True] * len(items)
    whites = [i for i, (_, _, white) in enumerate(items) if white]
    if whites:
        faces = np.array([f for _, f, _ in items], dtype=object)
        tree = shapely.STRtree(faces)
        for i in whites:
            below = [j for j in tree.query(faces[i], predicate="intersects").tolist()
                     if j < i and not items[j][2]]
            shown[i] = not any(shapely.relate(faces[i], faces[j])[0] == "2" for j in below)
    return [(label, face, keep) for (label, face, _), keep in zip(items, shown)]
