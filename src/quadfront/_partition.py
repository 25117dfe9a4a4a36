"""One domain cut into parts of balanced work by straight cut lines (``quadfront.parallel``).

Recursive bisection: a part (a set of simple polygons with holes, the pieces) is cut by a
straight line perpendicular to the x or the y axis, at the position that splits its
estimated work (quads: the integral of 1 / h^2, ``Sizing.count``) in the ratio of the
part counts each side gets, then each side again. Around the balanced position the line is
moved (at most ``MAX_IMBALANCE`` of the work away) to where it meets the boundary well:

- every crossing of the boundary at ``MIN_ANGLE`` or more, on the edge it crosses and on its
  two neighbours (a line grazing a hole, or running along a side, is refused);
- every other boundary vertex at least ``CLEARANCE`` local sizes from the line (a hole that
  the line just misses would leave a strip a few elements thin; the vertices of a finely
  traced curve next to where it crosses the line are that crossing, ``_own_curve``), and a
  corner at the end of a crossed edge ``CORNER_GAP`` sizes from the crossing along that
  edge (no tiny seed edge);
- no piece made smaller than ``MIN_PIECE`` local elements.

Among the lines that meet all three the one nearest the balance is taken, the longer axis of
the part's bounding box first; when none does, the best scored, searched wider when even that
is poor; a part no line cuts well is left whole. A polygon is cut exactly: its
boundary and the line are noded once and the faces polygonized, so both sides of a cut hold
the same coordinates, bitwise, and are seeded as one shared curve.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import shapely

__all__ = ["Cut", "Partition", "partition"]

MIN_ANGLE = 40.0
"""Degrees: the smallest angle a cut line may make with the boundary where it crosses it."""
CLEARANCE = 4.0
"""Local element sizes: how close a cut line may pass a boundary vertex it does not cross at
(the seeder refines a gap narrower than a few sizes, and its gradation spreads that along)."""
LONG_AXIS_BONUS = 1.25
"""A cut across the longer side of the bounding box is preferred unless the other one scores
this many times better (the shorter cut, the fewer seam vertices)."""
CORNER_TURN = 30.0
"""Degrees: a boundary vertex turning more than this is a corner the seeds keep."""
CORNER_GAP = 3.0
"""Local sizes: how close to a corner a cut line may cross the edge that ends there (the seeds
refine a short chain between the cut and the corner)."""
MIN_PIECE = 12.0
"""Estimated elements: the smallest piece a cut may leave."""
MAX_IMBALANCE = 0.04
"""The work fraction a cut line may move away from the balanced one to meet the boundary well."""
POOR = 0.5
"""A cut scoring below this (near a corner, along a side) is not made: when no position within
``WIDE_IMBALANCE`` of the work does better, the part is left whole (fewer parts)."""
WIDE_IMBALANCE = 0.15
"""The imbalance the second, wider search for a line accepts."""
_SCAN = 48          # positions tried each side of the balanced one, per axis
_BISECT = 40        # bisection steps for the balanced position

Work = Callable[[shapely.Polygon, int], float]
Size = Callable[[np.ndarray, int], np.ndarray]


@dataclass(frozen=True)
class Cut:
    """One cut line: ``x = at`` (axis 0) or ``y = at`` (axis 1), with how well it met the
    boundary (``score`` >= 1: every rule held) and how far from the balanced work it is."""

    axis: int
    at: float
    score: float
    imbalance: float


@dataclass
class Partition:
    """The pieces of the parts: ``polygons[i]`` came from input piece ``source[i]`` and goes
    to part ``part[i]``; ``work[p]`` is part p's estimated quads."""

    polygons: list = field(default_factory=list)
    source: list = field(default_factory=list)
    part: list = field(default_factory=list)
    work: list = field(default_factory=list)
    cuts: list = field(default_factory=list)


def partition(polygons: list, work: Work, size_at: Size, parts: int) -> Partition:
    """``polygons`` (shapely, one per input piece) cut into ``parts`` parts of balanced work:
    ``work(polygon, piece)`` estimates a polygon's quads, ``size_at(xy, piece)`` the local
    element sizes at points (n, 2)."""
    out = Partition()
    items = [(p, k) for k, p in enumerate(polygons)]
    _split(items, max(1, int(parts)), work, size_at, out)
    return out


def _split(items: list, n: int, work: Work, size_at: Size, out: Partition) -> None:
    if n == 1 or not items:
        p = len(out.work)
        out.work.append(sum(work(poly, k) for poly, k in items))
        for poly, k in items:
            out.polygons.append(poly)
            out.source.append(k)
            out.part.append(p)
        return
    n_left = n // 2
    frac = n_left / n
    x0, y0, x1, y1 = shapely.total_bounds([poly for poly, _ in items])
    axes = (0, 1) if x1 - x0 >= y1 - y0 else (1, 0)
    best: Cut | None = None
    for span, most in ((0.08, 2.0 * MAX_IMBALANCE), (0.3, WIDE_IMBALANCE)):
        for axis in axes:
            cut = _best_cut(items, axis, frac, work, size_at, span, most)
            if cut is None:
                continue
            if best is None or min(cut.score, 1.0) > LONG_AXIS_BONUS * min(best.score, 1.0):
                best = cut
        if best is not None and best.score >= POOR:
            break
    if best is None or best.score < POOR:  # no line meets the boundary well: it stays whole
        _split(items, 1, work, size_at, out)
        return
    out.cuts.append(best)
    left, right = [], []
    for poly, k in items:
        for face, side in _cut_polygon(poly, best.axis, best.at):
            (left if side == 0 else right).append((face, k))
    _split(left, n_left, work, size_at, out)
    _split(right, n - n_left, work, size_at, out)


def _side_work(items: list, axis: int, at: float, work: Work) -> float:
    """Estimated work of the side below ``at`` (clipped by rectangle: approximate, fast)."""
    total = 0.0
    for poly, k in items:
        lo, hi = poly.bounds[axis], poly.bounds[axis + 2]
        if hi <= at:
            total += work(poly, k)
        elif lo < at:
            total += _clipped_work(poly, k, axis, at, 0, work)
    return total


def _clipped_work(poly, k: int, axis: int, at: float, side: int, work: Work) -> float:
    part = _clip(poly, axis, at, side)
    return sum(work(g, k) for g in shapely.get_parts(part) if isinstance(g, shapely.Polygon)
               and not g.is_empty)


def _clip(poly, axis: int, at: float, side: int):
    x0, y0, x1, y1 = poly.bounds
    box = [x0 - 1.0, y0 - 1.0, x1 + 1.0, y1 + 1.0]
    box[axis + (2 if side == 0 else 0)] = at
    return shapely.clip_by_rect(poly, *box)


def _best_cut(items: list, axis: int, frac: float, work: Work, size_at: Size,
              span: float = 0.08, most: float = 2.0 * MAX_IMBALANCE) -> Cut | None:
    """The cut perpendicular to ``axis`` nearest the balance that meets the boundary well."""
    lo = min(poly.bounds[axis] for poly, _ in items)
    hi = max(poly.bounds[axis + 2] for poly, _ in items)
    total = sum(work(poly, k) for poly, k in items)
    if not hi > lo or total <= 0.0:
        return None
    a, b = lo, hi
    for _ in range(_BISECT):
        mid = 0.5 * (a + b)
        if _side_work(items, axis, mid, work) < frac * total:
            a = mid
        else:
            b = mid
    balanced = 0.5 * (a + b)
    span *= hi - lo
    tried = []
    for j in range(-_SCAN, _SCAN + 1):
        at = balanced + span * j / _SCAN
        if not lo < at < hi:
            continue
        imbalance = abs(_side_work(items, axis, at, work) / total - frac)
        if imbalance > most:
            continue
        tried.append(Cut(axis, at, _score(items, axis, at, work, size_at), imbalance))
    if not tried:
        return Cut(axis, balanced, _score(items, axis, balanced, work, size_at), 0.0)
    good = [c for c in tried if c.score >= 1.0 and c.imbalance <= MAX_IMBALANCE]
    if good:
        return min(good, key=lambda c: c.imbalance)
    return max(tried, key=lambda c: (round(c.score, 3), -c.imbalance))


def _score(items: list, axis: int, at: float, work: Work, size_at: Size) -> float:
    """How well the line meets the boundary: the least of the rules' ratios (>= 1: all hold)."""
    sin_min = math.sin(math.radians(MIN_ANGLE))
    score = 1.0
    for poly, k in items:
        if not poly.bounds[axis] < at < poly.bounds[axis + 2]:
            continue
        line = _line(poly, axis, at)
        inside = shapely.intersection(poly, line)
        if inside.is_empty:
            continue
        for ring in (poly.exterior, *poly.interiors):
            xy = np.asarray(ring.coords)[:-1]
            u = xy[:, axis] - at
            nxt = np.roll(np.arange(len(xy)), -1)
            d = xy[nxt] - xy
            length = np.hypot(d[:, 0], d[:, 1])
            sin = np.abs(d[:, axis]) / np.maximum(length, 1e-300)
            if (u == 0.0).any():  # through a vertex
                return 0.0
            h = size_at(xy, k)
            close = np.abs(u) < CLEARANCE * h
            cross = np.flatnonzero(u * u[nxt] < 0.0)
            near = np.zeros(len(xy), bool)
            prv = np.roll(np.arange(len(xy)), 1)
            turn = np.abs(np.arctan2(d[prv, 0] * d[:, 1] - d[prv, 1] * d[:, 0],
                                     (d[prv] * d).sum(axis=1)))
            for e in cross.tolist():
                near[[e, nxt[e]]] = True
                _own_curve(near, xy, u, h, turn, e, int(nxt[e]), length[e])
                # the crossed edge, and a neighbour whose shared vertex is close to the line
                around = [e] + ([e - 1] if close[e] else []) + ([nxt[e]] if close[nxt[e]] else [])
                score = min(score, float(sin[around].min()) / sin_min)
                # a corner next to the crossing: the seeds would keep a tiny edge between
                for v in (e, int(nxt[e])):
                    if turn[v] > math.radians(CORNER_TURN):
                        gap = abs(u[v]) / max(sin[e], 1e-12)  # along the edge, to the line
                        score = min(score, gap / (CORNER_GAP * h[v]))
            rest = ~near
            if rest.any():
                dist = shapely.distance(shapely.points(xy[rest]), inside)
                score = min(score, float(np.min(dist / (CLEARANCE * h[rest]))))
        for side in (0, 1):
            for g in shapely.get_parts(_clip(poly, axis, at, side)):
                if isinstance(g, shapely.Polygon) and not g.is_empty:
                    score = min(score, work(g, k) / MIN_PIECE)
    return score


def _own_curve(near: np.ndarray, xy: np.ndarray, u: np.ndarray, h: np.ndarray,
               turn: np.ndarray, e: int, f: int, length: float) -> None:
    """Mark the vertices of the curve that crosses the line between ring vertices e and f:
    those within ``CLEARANCE`` local sizes of the crossing along the ring, while the ring
    runs away from the line (at least half as far from it as along the ring) and turns by at
    most ``CORNER_TURN`` at each. A finely traced smooth curve crossing the line is not a
    boundary grazing it; a jagged one (a traced shore) still is."""
    limit = math.radians(CORNER_TURN)
    n = len(xy)
    t = abs(u[e]) / max(abs(u[e]) + abs(u[f]), 1e-300)   # the crossing, from e towards f
    for start, step, arc in ((e, -1, t * length), (f, 1, (1.0 - t) * length)):
        v = start
        for _ in range(n - 2):
            w = (v + step) % n
            arc += float(np.hypot(*(xy[w] - xy[v])))
            if (arc >= CLEARANCE * h[w] or abs(u[w]) < 0.5 * arc or u[w] * u[v] <= 0.0
                    or turn[v] > limit):
                break
            near[w] = True
            v = w


def _line(poly, axis: int, at: float):
    x0, y0, x1, y1 = poly.bounds
    pad = 1.0 + (x1 - x0) + (y1 - y0)
    if axis == 0:
        return shapely.LineString([(at, y0 - pad), (at, y1 + pad)])
    return shapely.LineString([(x0 - pad, at), (x1 + pad, at)])


def _cut_polygon(poly, axis: int, at: float) -> list:
    """``[(face, side)]``: the polygon cut by the line (side 0 below ``at``, 1 above); the
    faces share the noded coordinates of the cut exactly. A polygon the line misses is
    returned whole."""
    x0, _, x1, _ = poly.bounds[axis], None, poly.bounds[axis + 2], None
    if not x0 < at < x1:
        return [(poly, 0 if x1 <= at else 1)]
    noded = shapely.union_all([poly.boundary, _line(poly, axis, at)])
    faces = shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
    out = []
    shapely.prepare(poly)
    for face in faces:
        p = face.point_on_surface()
        if not poly.contains(p):  # a hole of the polygon
            continue
        out.append((face, 0 if p.coords[0][axis] < at else 1))
    return out
