"""What the DXF and SVG readers share: tolerances, curve sampling, the faces of a set of curves
and which of them are filled, overlaps resolved into conformal regions, the `Drawing` they
return and the one warning line that names what was not read (see `quadfront.drawings`).
"""
from __future__ import annotations

import math
import warnings
from collections import Counter
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from quadfront.errors import DomainError

__all__ = ["EXTENSIONS", "FLATTEN_RTOL", "JOIN_RTOL", "SLIVER_RTOL", "Drawing", "DrawingWarning"]

FLATTEN_RTOL = 1e-4
"""Default chord deviation of flattened curves, times the drawing's bounding-box diagonal."""
JOIN_RTOL = 1e-6
"""Curve ends closer than this times the drawing's diagonal are joined into one vertex."""
SLIVER_RTOL = 1e-12
"""Faces and overlap pieces smaller than this times the drawing's bbox area are dropped."""

EXTENSIONS = (".dxf", ".svg")


class DrawingWarning(UserWarning):
    """Entities of a drawing that were not read (named and counted by type)."""


class Drawing(list):
    """The regions of a drawing as ``[(label, [exterior, hole, ...]), ...]``, with its units
    and its open lines and points inside the regions: embedded constraints
    (``quadfront.embed.Constraint``)."""

    units: str | None = None
    constraints: tuple = ()


def require(module: str, ext: str) -> Any:
    """Import the parser ``module`` of the ``ext`` files, or one line saying how to get it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise DomainError(f"reading {ext} files needs {module}: pip install 'quadfront[cad]'"
                          ) from None


# --- tolerances and sampling ------------------------------------------------------------------


def tolerances(lo: np.ndarray, hi: np.ndarray, tolerance: float | None, where: str
               ) -> tuple[float, float]:
    """``(flatten, join)`` tolerances of a drawing whose bounding box is ``lo``..``hi``."""
    diag = float(np.hypot(*(np.asarray(hi) - np.asarray(lo))))
    if not math.isfinite(diag) or diag <= 0:
        raise DomainError(f"{where} has no extent: all its curves are in one point")
    flat = FLATTEN_RTOL * diag if tolerance is None else float(tolerance)
    scale = float(np.abs(np.concatenate([lo, hi])).max())
    join = max(JOIN_RTOL * diag, 64 * np.finfo(np.float64).eps * scale)
    return flat, min(join, 0.5 * flat)


def circle_divisions(radius: float, tol: float) -> int:
    """Chords per turn of a circle of ``radius`` deviating at most ``tol`` (a multiple of 4)."""
    if radius <= tol:
        return 8
    step = 2.0 * math.acos(1.0 - tol / radius)
    n = max(8, math.ceil(2.0 * math.pi / step))
    return min(4 * math.ceil(n / 4), 1 << 20)


def grid_angles(a0: float, sweep: float, n: int) -> np.ndarray:
    """The angles ``2 pi k / n`` strictly inside the arc from ``a0`` turning by ``sweep``.

    Grid angles closer than a quarter step to an end are left out (no tiny chords); the
    result runs in the arc's direction.
    """
    step = 2.0 * math.pi / n
    lo, hi = (a0, a0 + sweep) if sweep > 0 else (a0 + sweep, a0)
    k = np.arange(math.floor(lo / step) + 1, math.ceil(hi / step))
    ang = k * step
    ang = ang[(ang - lo > 0.25 * step) & (hi - ang > 0.25 * step)]
    return ang if sweep > 0 else ang[::-1]


def cubic_points(p: np.ndarray, tol: float, depth: int = 0) -> list[np.ndarray]:
    """Points after ``p[0]`` of the cubic Bezier ``p`` (4, 2) within ``tol`` (ends included).

    Split in halves until the control points are within ``tol`` of the chord (the curve lies
    in their convex hull, so its deviation from the chord is at most that distance).
    """
    chord = p[3] - p[0]
    length = float(np.hypot(*chord))
    if length > 0:
        q = p[1:3] - p[0]
        d = np.abs(chord[0] * q[:, 1] - chord[1] * q[:, 0]) / length
    else:
        d = np.hypot(*(p[1:3] - p[0]).T)
    if d.max() <= tol or depth >= 24:
        return [p[3]]
    a = 0.5 * (p[:-1] + p[1:])
    b = 0.5 * (a[:-1] + a[1:])
    c = 0.5 * (b[0] + b[1])
    left = np.array([p[0], a[0], b[0], c])
    right = np.array([c, b[1], a[2], p[3]])
    return cubic_points(left, tol, depth + 1) + cubic_points(right, tol, depth + 1)


# --- faces of curves and their fill -----------------------------------------------------------


def faces(lines: list[np.ndarray]) -> list[Polygon]:
    """The bounded faces of the planar arrangement of the polylines ``lines`` (noded)."""
    geoms = [shapely.linestrings(a) for a in lines if len(a) >= 2]
    if not geoms:
        return []
    noded = shapely.unary_union(geoms)
    return [g for g in shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
            if g.area > 0]


def nesting_depth(polys: list[Polygon]) -> np.ndarray:
    """Per face, how many other faces' exteriors enclose it (even: filled, odd: a hole)."""
    if not polys:
        return np.zeros(0, dtype=int)
    shells = np.array([Polygon(p.exterior) for p in polys], dtype=object)
    probes = np.array([p.representative_point() for p in polys], dtype=object)
    pi, si = shapely.STRtree(shells).query(probes, predicate="within")
    own = pi != si
    return np.bincount(pi[own], minlength=len(polys))


def winding_numbers(loops: list[np.ndarray], probes: np.ndarray) -> np.ndarray:
    """Winding number of each closed loop sum at each probe point (loops are open arrays)."""
    total = np.zeros(len(probes), dtype=np.int64)
    px, py = probes[:, 0:1], probes[:, 1:2]
    for loop in loops:
        a = loop
        b = np.roll(loop, -1, axis=0)
        ax, ay, bx, by = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
        side = (bx - ax) * (py - ay) - (px - ax) * (by - ay)
        up = (ay <= py) & (by > py) & (side > 0)
        down = (ay > py) & (by <= py) & (side < 0)
        total += up.sum(axis=1) - down.sum(axis=1)
    return total


def filled_area(loops: list[np.ndarray], rule: str) -> list[Polygon]:
    """The polygons the fill rule ("nonzero" or "evenodd") fills inside closed ``loops``.

    The filled faces of the loops' arrangement, merged where they meet along an edge (the
    merge drops the common edges and keeps every other vertex as it is).
    """
    polys = faces([np.vstack([a, a[:1]]) for a in loops])
    if not polys:
        return []
    probes = shapely.get_coordinates([p.representative_point() for p in polys])
    w = winding_numbers(loops, probes)
    keep = (w % 2 == 1) if rule == "evenodd" else (w != 0)
    filled = [p for p, k in zip(polys, keep) if k]
    if len(filled) < 2:
        return filled
    merged = shapely.coverage_union_all(np.array(filled, dtype=object))
    return [g for g in shapely.get_parts(merged) if isinstance(g, Polygon)]


# --- regions ----------------------------------------------------------------------------------


def resolve_overlaps(items: list[tuple[str, Polygon, bool]], area_tol: float
                     ) -> list[tuple[str, Polygon]]:
    """Conformal regions from ``(label, polygon, shown)`` items, the first ones on top.

    Where items overlap, the one listed first keeps the common area and the later ones lose
    it (their boundary then runs along the first one's, vertex for vertex). Items with
    ``shown`` False only cut (an eraser); they are not regions themselves.
    """
    polys = np.array([poly for _, poly, _ in items], dtype=object)
    hits = [[] for _ in items]
    if len(items) > 1:
        ii, jj = shapely.STRtree(polys).query(polys, predicate="intersects")
        for i, j in zip(ii.tolist(), jj.tolist()):
            if j < i:
                hits[i].append(j)
    out: list[tuple[str, Polygon]] = []
    for i, (label, poly, shown) in enumerate(items):
        if not shown:
            continue
        geom: BaseGeometry = poly
        for j in sorted(hits[i]):
            top = polys[j]
            if geom.is_empty or not _overlap(geom, top, area_tol):
                continue
            try:
                geom = geom.difference(top)
            except shapely.errors.GEOSException:
                geom = shapely.difference(geom, top, grid_size=area_tol ** 0.5)
        parts = [g for g in shapely.get_parts(geom) if isinstance(g, Polygon)
                 and g.area > area_tol]
        out += [(label if len(parts) == 1 else f"{label}, part {k}", g)
                for k, g in enumerate(parts)]
    return out


def even_odd_layers(items: list[tuple[str, Polygon, Any]], area_tol: float
                    ) -> list[tuple[str, Polygon]]:
    """Regions from ``(label, face, group)`` items: the groups' faces nest as loops do.

    A point is filled when the faces of an odd number of groups cover it (covered twice: a
    hole), and belongs to the smallest face covering it. Faces that only meet along curves
    stay whole (conformal regions), and so does a face that fills a hole of another group. A
    face drawn again on another group (the same area, up to ``area_tol``) counts once.
    """
    polys = np.array([poly for _, poly, _ in items], dtype=object)
    areas = shapely.area(polys)
    over: list[list[int]] = [[] for _ in items]
    copy = np.zeros(len(items), dtype=bool)
    if len(items) > 1:
        ii, jj = shapely.STRtree(polys).query(polys, predicate="intersects")
        for i, j in zip(ii.tolist(), jj.tolist()):
            if items[i][2] != items[j][2] and _overlap(polys[i], polys[j], area_tol):
                if i < j and not copy[i] and _overlay(shapely.symmetric_difference, polys[i],
                                                      polys[j], area_tol).area <= area_tol:
                    copy[j] = True
                over[i].append(j)
        over = [[j for j in js if not copy[j]] for js in over]
    out: list[tuple[str, Polygon]] = []
    for i, (label, poly, _) in enumerate(items):
        if copy[i]:
            continue
        geom: BaseGeometry = poly
        inner = [j for j in over[i] if (areas[j], j) < (areas[i], i)]
        outer = [j for j in over[i] if (areas[j], j) > (areas[i], i)]
        if inner:   # a smaller face owns what it covers
            geom = _overlay(shapely.difference, geom, shapely.union_all(polys[inner]), area_tol)
        if outer and not geom.is_empty:   # covered by an odd number of larger faces: a hole
            odd = polys[outer[0]]
            for j in outer[1:]:
                odd = _overlay(shapely.symmetric_difference, odd, polys[j], area_tol)
            geom = _overlay(shapely.difference, geom, odd, area_tol)
        parts = [g for g in shapely.get_parts(geom) if isinstance(g, Polygon)
                 and g.area > area_tol]
        out += [(label if len(parts) == 1 else f"{label}, part {k}", g)
                for k, g in enumerate(parts)]
    return out


def _overlap(a: BaseGeometry, b: BaseGeometry, area_tol: float) -> bool:
    """True when the interiors of ``a`` and ``b`` share more than ``area_tol`` of area (less
    is round-off between two drawings of one curve, left to the snapping of shared curves)."""
    if shapely.relate(a, b)[0] != "2":
        return False
    return _overlay(shapely.intersection, a, b, area_tol).area > area_tol


def _overlay(op: Any, a: BaseGeometry, b: BaseGeometry, area_tol: float) -> BaseGeometry:
    try:
        return op(a, b)
    except shapely.errors.GEOSException:   # robustness failure: overlay on a fine grid
        return op(a, b, grid_size=area_tol ** 0.5)


def to_drawing(regions: list[tuple[str, Polygon]], units: str | None, where: str,
               constraints: tuple = ()) -> Drawing:
    """The `Drawing` of ``(origin, polygon)`` regions, labelled as `quadfront._sources` does."""
    if not regions:
        raise DomainError(f"{where} holds no closed shape to mesh")
    out = Drawing()
    for i, (origin, poly) in enumerate(regions):
        rings = [shapely.get_coordinates(poly.exterior)]
        rings += [shapely.get_coordinates(h) for h in poly.interiors]
        out.append((f"region {i} ({origin})", rings))
    out.units = units
    out.constraints = tuple(constraints)
    return out


def embedded(lines: list[tuple[str, np.ndarray]], regions: list[tuple[str, Polygon]],
             tol: float) -> tuple[list, int]:
    """``(constraints, outside)``: the open ``(label, (n, 2) points)`` lines (one point: a
    point) lying in the regions (within ``tol``) as embedded constraints named by their label,
    and how many lie outside every region (not read)."""
    from quadfront.embed import make

    if not lines or not regions:
        return [], len(lines)
    area = shapely.buffer(shapely.union_all([poly for _, poly in regions]), tol)
    out, outside = [], 0
    for label, xy in lines:
        geom = shapely.points(xy[0]) if len(xy) == 1 else shapely.linestrings(xy)
        if shapely.covers(area, geom):
            out.append(make(xy, label, None, label))
        else:
            outside += 1
    return out, outside


def warn_skipped(where: str, skipped: Counter, extra: list[str] | None = None) -> None:
    """One warning line naming, by type and count, what the drawing holds but was not read."""
    parts = [f"{n} {kind}" for kind, n in sorted(skipped.items(), key=lambda kv: (-kv[1], kv[0]))]
    parts += extra or []
    if parts:
        warnings.warn(f"{where}: not read: {', '.join(parts)}", DrawingWarning, stacklevel=4)


def fmt(p: Any) -> str:
    return f"({float(p[0]):.6g}, {float(p[1]):.6g})"
