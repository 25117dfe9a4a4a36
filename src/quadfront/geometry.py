"""Geometric predicates and quad measures (numba kernels on scalars).

Every tolerance is passed in by the caller, scaled to the local element size;
the engine works on coordinates normalised so the domain is about 1 across.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def orient(ax, ay, bx, by, cx, cy):
    """Twice the signed area of triangle abc (> 0 when counter-clockwise)."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def angle_from(ux, uy, vx, vy):
    """Counter-clockwise angle from direction u to direction v, in [0, 2 pi)."""
    a = math.atan2(ux * vy - uy * vx, ux * vx + uy * vy)
    if a < 0.0:
        a += TWO_PI
    return a


@njit(cache=True)
def inner_angle(px, py, nx, ny, qx, qy):
    """Inner angle at p of a front running q -> p -> n (interior on the left), in (0, 2 pi]."""
    a = angle_from(nx - px, ny - py, qx - px, qy - py)
    if a <= 0.0:
        a = TWO_PI
    return a


@njit(cache=True)
def point_segment_dist2(px, py, ax, ay, bx, by):
    """Squared distance from point p to segment ab."""
    dx = bx - ax
    dy = by - ay
    ll = dx * dx + dy * dy
    t = 0.0
    if ll > 0.0:
        t = ((px - ax) * dx + (py - ay) * dy) / ll
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    ex = ax + t * dx - px
    ey = ay + t * dy - py
    return ex * ex + ey * ey


@njit(cache=True)
def segments_intersect(ax, ay, bx, by, cx, cy, dx, dy):
    """True when closed segments ab and cd intersect (touching counts)."""
    d1 = orient(cx, cy, dx, dy, ax, ay)
    d2 = orient(cx, cy, dx, dy, bx, by)
    d3 = orient(ax, ay, bx, by, cx, cy)
    d4 = orient(ax, ay, bx, by, dx, dy)
    if ((d1 > 0.0 and d2 < 0.0) or (d1 < 0.0 and d2 > 0.0)) and (
        (d3 > 0.0 and d4 < 0.0) or (d3 < 0.0 and d4 > 0.0)
    ):
        return True
    # collinear / touching cases
    if d1 == 0.0 and point_segment_dist2(ax, ay, cx, cy, dx, dy) == 0.0:
        return True
    if d2 == 0.0 and point_segment_dist2(bx, by, cx, cy, dx, dy) == 0.0:
        return True
    if d3 == 0.0 and point_segment_dist2(cx, cy, ax, ay, bx, by) == 0.0:
        return True
    if d4 == 0.0 and point_segment_dist2(dx, dy, ax, ay, bx, by) == 0.0:
        return True
    return False


@njit(cache=True)
def segment_segment_dist2(ax, ay, bx, by, cx, cy, dx, dy):
    """Squared distance between segments ab and cd (0 when they intersect)."""
    if segments_intersect(ax, ay, bx, by, cx, cy, dx, dy):
        return 0.0
    d = point_segment_dist2(ax, ay, cx, cy, dx, dy)
    e = point_segment_dist2(bx, by, cx, cy, dx, dy)
    if e < d:
        d = e
    e = point_segment_dist2(cx, cy, ax, ay, bx, by)
    if e < d:
        d = e
    e = point_segment_dist2(dx, dy, ax, ay, bx, by)
    if e < d:
        d = e
    return d


@njit(cache=True)
def quad_min_sj(q):
    """Scaled Jacobian of a quad given as a (4, 2) array: min over corners of the sine of the angle."""
    worst = 1.0
    for k in range(4):
        ax = q[(k + 3) % 4, 0] - q[k, 0]
        ay = q[(k + 3) % 4, 1] - q[k, 1]
        bx = q[(k + 1) % 4, 0] - q[k, 0]
        by = q[(k + 1) % 4, 1] - q[k, 1]
        la = math.sqrt(ax * ax + ay * ay)
        lb = math.sqrt(bx * bx + by * by)
        if la == 0.0 or lb == 0.0:
            return -1.0
        s = (bx * ay - by * ax) / (la * lb)
        if s < worst:
            worst = s
    return worst


@njit(cache=True)
def quad_rs(q):
    """The paper's squareness R^s (eq. 11) of a (4, 2) quad; 0 when not strictly convex."""
    amin = 10.0
    amax = -1.0
    lmin = 1e300
    lmax = 0.0
    for k in range(4):
        ax = q[(k + 3) % 4, 0] - q[k, 0]
        ay = q[(k + 3) % 4, 1] - q[k, 1]
        bx = q[(k + 1) % 4, 0] - q[k, 0]
        by = q[(k + 1) % 4, 1] - q[k, 1]
        cr = bx * ay - by * ax
        if cr <= 0.0:
            return 0.0
        a = math.atan2(cr, ax * bx + ay * by)
        if a < amin:
            amin = a
        if a > amax:
            amax = a
        lb = math.sqrt(bx * bx + by * by)
        if lb < lmin:
            lmin = lb
        if lb > lmax:
            lmax = lb
    half = 0.5 * math.pi
    v = (amin / half) * (2.0 - amax / half) * (lmin / lmax)
    if v <= 0.0:
        return 0.0
    return v ** (1.0 / 3.0)


@njit(cache=True)
def corner_angle(q, k):
    """Interior angle of quad q at corner k (radians, counter-clockwise quad)."""
    ax = q[(k + 1) % 4, 0] - q[k, 0]
    ay = q[(k + 1) % 4, 1] - q[k, 1]
    bx = q[(k + 3) % 4, 0] - q[k, 0]
    by = q[(k + 3) % 4, 1] - q[k, 1]
    return angle_from(ax, ay, bx, by)


def coordinate_keys(xy) -> np.ndarray:
    """One complex number per point of ``xy`` (n, 2): equal exactly when the coordinates are
    bitwise equal (-0.0 counts as 0.0)."""
    a = np.ascontiguousarray(np.asarray(xy, dtype=np.float64).reshape(-1, 2) + 0.0)
    return a.view(np.complex128).reshape(-1)


def polygon_area(xy: np.ndarray, centred: bool = False) -> float:
    """Signed area of a polygon given as an open ring ``(n, 2)`` (positive when counter-clockwise).

    The shoelace formula. ``centred`` runs it on coordinates relative to the vertex mean, so a
    ring far from the origin keeps its accuracy (domains in user coordinates); the engine's
    rings, about 1 across and centred at 0, do not need it.
    """
    if centred:
        c = xy - xy.mean(axis=0)
        x, y = c[:, 0], c[:, 1]
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    x = xy[:, 0]
    y = xy[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def cell_areas(points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Signed area per cell ``(m,)`` of polygonal cells ``(m, k)`` (quads, triangles), positive
    when counter-clockwise: the shoelace formula over each cell's corners."""
    p = points[cells]
    x, y = p[..., 0], p[..., 1]
    return 0.5 * (x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y).sum(axis=-1)


def wraps_once(points: np.ndarray, quads, v: int) -> bool:
    """The corner angles at v of ``quads`` (each a counter-clockwise 4-sequence holding v
    once) sum to one full turn: v's star covers a neighbourhood of v exactly once."""
    tot = 0.0
    vx, vy = points[v].tolist()
    for q in quads:
        q = list(q)
        k = q.index(v)
        px, py = points[q[(k + 1) % 4]].tolist()
        qx, qy = points[q[(k + 3) % 4]].tolist()
        ax, ay, bx, by = px - vx, py - vy, qx - vx, qy - vy
        tot += math.atan2(ax * by - ay * bx, ax * bx + ay * by)
    return abs(tot - TWO_PI) < 1e-6


@njit(cache=True)
def wraps_once_all(p: np.ndarray, qs: np.ndarray, verts: np.ndarray) -> bool:
    """``wraps_once`` for every vertex of ``verts`` over its quads among ``qs`` (rows
    holding it, in order: the same sums)."""
    for v in verts:
        vx, vy = p[v, 0], p[v, 1]
        tot = 0.0
        for i in range(qs.shape[0]):
            for k in range(4):
                if qs[i, k] == v:
                    a, b = qs[i, (k + 1) % 4], qs[i, (k + 3) % 4]
                    ax, ay = p[a, 0] - vx, p[a, 1] - vy
                    bx, by = p[b, 0] - vx, p[b, 1] - vy
                    tot += math.atan2(ax * by - ay * bx, ax * bx + ay * by)
                    break
        if not abs(tot - TWO_PI) < 1e-6:
            return False
    return True
