"""Quality-guarded smoothing of an all-quad mesh: interior vertices move, fixed ones never do.

Quality of a quad is the Verdict/Knupp *shape* metric, the minimum over its four corners of

    q = 2 cross(e, f) / (|e|^2 + |f|^2)        (e, f: the corner's incoming and outgoing edge)

that is the corner's scaled Jacobian cross(e, f) / (|e| |f|) times the adjacent-edge-ratio
factor 2 r / (1 + r^2), r = |e| / |f|: 1 for a square, lower for skewed or stretched corners,
<= 0 for a reflex or inverted one. A grid of equal rectangles is a local optimum, so stretched
rows keep their shape.

Each sweep visits the vertices in index order (Gauss-Seidel). Vertex v has two candidate
displacements, tried in this order, each as a full step and, if that is refused, a half step:

1. Laplacian: to the mean of its edge neighbours;
2. angle-based (Zhou & Shimada 2000): each edge neighbour n turns v about n until n-v bisects
   the angle that the two quads sharing n-v make at n; to the mean of those positions.

(The isoparametric "parallelogram" position a + c - b and the area-weighted centroid of the quads
were tried too: on jiggled grids and triangle-split meshes they added nothing to these two.)

A position is accepted when every incident quad stays strictly convex, the worst scaled Jacobian
of the incident quads does not fall below min(its old value, the mesh's worst before smoothing),
and the key (worst q, mean q) of the incident quads improves: the worst grows by more than
``_EPS_KEY``, or it does not shrink and the mean grows by more than ``_EPS_KEY``. Of the
accepted positions the better key wins. Hence neither the mesh's worst q nor its worst scaled
Jacobian ever decreases, and a valid mesh stays valid.

A vertex moves only if its quads close one fan around it (so the mesh boundary and non-manifold
vertices never move, whatever ``fixed`` says). It is visited again only if it or a vertex of its
quads moved by more than ``tol`` times its local edge length (the root mean square distance to
its edge neighbours) in the previous sweep; smoothing stops when none did, or after
``iterations`` sweeps. All thresholds are dimensionless and the kernel works in coordinates
relative to v, so a mesh scaled by 1e-6 or shifted by 1e7 is smoothed the same way.

``_smooth_kernel`` (numba, over a CSR vertex -> corner incidence) and ``_smooth_reference``
(numpy over dictionaries) implement the same algorithm; the tests compare them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


__all__ = ["smooth"]

_EPS_KEY = 1e-9  # dimensionless margin for "the quality key improved"
_EPS_SJ = 1e-12  # covers rounding in "shape q <= scaled Jacobian"


def smooth(
    points: np.ndarray,
    quads: np.ndarray,
    fixed: np.ndarray | None = None,
    *,
    iterations: int = 10,
    tol: float = 1e-4,
) -> np.ndarray:
    """Return a smoothed copy of ``points``; vertices with ``fixed[i]`` keep their exact coordinates.

    ``quads`` are counter-clockwise. A vertex whose quads do not close a fan around it (the mesh
    boundary, a non-manifold vertex) or that belongs to no quad never moves either, so
    ``fixed=None`` smooths every vertex inside the mesh. ``iterations`` bounds the number of
    sweeps; ``tol`` is the smallest move, relative to the local edge length, that keeps the
    neighbourhood active.
    """
    pts, qs, movable = prepare(points, quads, fixed)
    if len(qs) == 0 or iterations <= 0 or not movable.any():
        return pts
    inc_ptr, inc = incidence(qs, len(pts))
    floor = _worst_jacobian(pts, qs.ravel())
    _smooth_kernel(pts, qs.ravel(), inc_ptr, inc, movable, int(iterations), float(tol), floor)
    return pts


def prepare(
    points: np.ndarray, quads: np.ndarray, fixed: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checked float64 copy of the points, int64 quads and the mask of not-fixed vertices."""
    pts = np.array(points, dtype=np.float64, order="C", copy=True)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (n, 2), got {pts.shape}")
    qs = np.ascontiguousarray(quads, dtype=np.int64)
    if qs.size == 0:
        qs = qs.reshape(0, 4)
    if qs.ndim != 2 or qs.shape[1] != 4:
        raise ValueError(f"quads must have shape (m, 4), got {qs.shape}")
    n = len(pts)
    if len(qs) and (qs.min() < 0 or qs.max() >= n):
        raise ValueError(f"quads refer to vertices outside 0..{n - 1}")
    if fixed is None:
        return pts, qs, np.ones(n, dtype=bool)
    fixed = np.asarray(fixed, dtype=bool)
    if fixed.shape != (n,):
        raise ValueError(f"fixed must have shape ({n},), got {fixed.shape}")
    return pts, qs, ~fixed


# The smoothing's scaled Jacobian, det / sqrt(|e1|^2 |e2|^2) and -1 at a degenerate corner:
# ``corner_jacobian`` in the kernels, ``corner_scaled_jacobian`` its array form (the same
# arithmetic, bit for bit). Not quality.per_quad_scaled_jacobian: that one multiplies hypot
# lengths and gives 0 at a degenerate corner, so its last bits differ, and the floors and
# thresholds of smooth and optimize_worst are decided with this one.
def corner_scaled_jacobian(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """(m, 4): cross(e1, e2) / (|e1| |e2|) at each corner of each quad (degenerate: -1)."""
    return _corner_sj_kernel(np.ascontiguousarray(points, np.float64),
                             np.ascontiguousarray(quads, np.int64).reshape(-1, 4))


@njit(cache=True)
def _corner_sj_kernel(points, quads):
    out = np.empty((quads.shape[0], 4))
    for i in range(quads.shape[0]):
        for k in range(4):
            a, o, b = quads[i, (k + 3) % 4], quads[i, k], quads[i, (k + 1) % 4]
            ex, ey = points[o, 0] - points[a, 0], points[o, 1] - points[a, 1]
            fx, fy = points[b, 0] - points[o, 0], points[b, 1] - points[o, 1]
            out[i, k] = corner_jacobian(ex, ey, fx, fy, ex * ex + ey * ey, fx * fx + fy * fy)
    return out


def scaled_jacobian_min(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Per quad, the minimum over corners of the scaled Jacobian (degenerate: -1)."""
    return corner_scaled_jacobian(points, quads).min(axis=1)


def incidence(quads: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR vertex -> incident corners: ``inc[inc_ptr[v]:inc_ptr[v + 1]]`` index ``quads.ravel()``.

    Corners come in quad order, so the kernel and the reference visit a star the same way.
    """
    flat = quads.ravel()
    inc = np.argsort(flat, kind="stable").astype(np.int64, copy=False)
    inc_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat, minlength=n), out=inc_ptr[1:])
    return inc_ptr, inc


# ---------------------------------------------------------------- numba kernel
#
# A star is the incident quads (v, a, b, c) of v, counter-clockwise, stored per quad with
# coordinates relative to v: columns ax ay bx by cx cy, the fixed edges e1 = b - a, e2 = c - b,
# their squared lengths l1 l2, and the shape q of the corner at b (which v does not move).

STAR_AX, STAR_AY, _BX, _BY, _CX, _CY, _E1X, _E1Y, _E2X, _E2Y, _L1, _L2, _QB = range(13)
STAR_COLS = 13


@njit(cache=True)
def _shape(ex: float, ey: float, fx: float, fy: float, le: float, lf: float) -> float:
    """Shape q of the corner between incoming edge e and outgoing edge f (squared lengths given)."""
    s = le + lf
    if s <= 0.0:
        return -1.0
    return 2.0 * (ex * fy - ey * fx) / s


@njit(cache=True)
def corner_jacobian(ex: float, ey: float, fx: float, fy: float, le: float, lf: float) -> float:
    """Scaled Jacobian of the corner between incoming edge e and outgoing edge f."""
    p = le * lf
    if p <= 0.0:
        return -1.0
    return (ex * fy - ey * fx) / math.sqrt(p)


@njit(cache=True)
def _worst_jacobian(pts: np.ndarray, qf: np.ndarray) -> float:
    """Worst scaled Jacobian over all corners of the flattened quads ``qf``."""
    worst = np.inf
    for base in range(0, qf.shape[0], 4):
        for k in range(4):
            p, o, r = qf[base + (k + 3) % 4], qf[base + k], qf[base + (k + 1) % 4]
            ex, ey = pts[o, 0] - pts[p, 0], pts[o, 1] - pts[p, 1]
            fx, fy = pts[r, 0] - pts[o, 0], pts[r, 1] - pts[o, 1]
            j = corner_jacobian(ex, ey, fx, fy, ex * ex + ey * ey, fx * fx + fy * fy)
            worst = min(worst, j)
    return worst


@njit(cache=True)
def gather_star(
    pts: np.ndarray,
    qf: np.ndarray,
    inc: np.ndarray,
    lo: int,
    k: int,
    v: int,
    star: np.ndarray,
    ids: np.ndarray,
    pair: np.ndarray,
) -> bool:
    """Fill the star of v; False unless its quads close one fan (then v must not move)."""
    vx, vy = pts[v, 0], pts[v, 1]
    for i in range(k):
        f = inc[lo + i]
        base = f - f % 4
        for j in range(3):
            ids[i, j] = qf[base + (f + 1 + j) % 4]
        a, b, c = ids[i, 0], ids[i, 1], ids[i, 2]
        ax, ay = pts[a, 0] - vx, pts[a, 1] - vy
        bx, by = pts[b, 0] - vx, pts[b, 1] - vy
        cx, cy = pts[c, 0] - vx, pts[c, 1] - vy
        e1x, e1y, e2x, e2y = bx - ax, by - ay, cx - bx, cy - by
        l1, l2 = e1x * e1x + e1y * e1y, e2x * e2x + e2y * e2y
        star[i, STAR_AX], star[i, STAR_AY], star[i, _BX], star[i, _BY] = ax, ay, bx, by
        star[i, _CX], star[i, _CY] = cx, cy
        star[i, _E1X], star[i, _E1Y], star[i, _E2X], star[i, _E2Y] = e1x, e1y, e2x, e2y
        star[i, _L1], star[i, _L2] = l1, l2
        star[i, _QB] = _shape(e1x, e1y, e2x, e2y, l1, l2)
    for i in range(k):
        pair[i] = -1
        for j in range(k):
            if j != i and ids[j, 0] == ids[i, 0]:
                return False
            if ids[j, 2] == ids[i, 0]:
                pair[i] = j
        if pair[i] < 0:
            return False
    return True


@njit(cache=True)
def _star_key(star: np.ndarray, k: int, dx: float, dy: float) -> tuple[float, float]:
    """(worst q, mean q) of the star's quads with v displaced by (dx, dy)."""
    worst = np.inf
    total = 0.0
    for i in range(k):
        e0x, e0y = star[i, STAR_AX] - dx, star[i, STAR_AY] - dy
        e3x, e3y = dx - star[i, _CX], dy - star[i, _CY]
        l0 = e0x * e0x + e0y * e0y
        l3 = e3x * e3x + e3y * e3y
        e1x, e1y, e2x, e2y = star[i, _E1X], star[i, _E1Y], star[i, _E2X], star[i, _E2Y]
        qv = _shape(e3x, e3y, e0x, e0y, l3, l0)
        qa = _shape(e0x, e0y, e1x, e1y, l0, star[i, _L1])
        qc = _shape(e2x, e2y, e3x, e3y, star[i, _L2], l3)
        q = min(min(qv, qa), min(qc, star[i, _QB]))
        total += q
        worst = min(worst, q)
    return worst, total / k


@njit(cache=True)
def _star_jacobian(star: np.ndarray, k: int, dx: float, dy: float) -> float:
    """Worst scaled Jacobian of the star's quads with v displaced by (dx, dy)."""
    worst = np.inf
    for i in range(k):
        e0x, e0y = star[i, STAR_AX] - dx, star[i, STAR_AY] - dy
        e3x, e3y = dx - star[i, _CX], dy - star[i, _CY]
        l0 = e0x * e0x + e0y * e0y
        l3 = e3x * e3x + e3y * e3y
        e1x, e1y, e2x, e2y = star[i, _E1X], star[i, _E1Y], star[i, _E2X], star[i, _E2Y]
        l1, l2 = star[i, _L1], star[i, _L2]
        jv = corner_jacobian(e3x, e3y, e0x, e0y, l3, l0)
        ja = corner_jacobian(e0x, e0y, e1x, e1y, l0, l1)
        jb = corner_jacobian(e1x, e1y, e2x, e2y, l1, l2)
        jc = corner_jacobian(e2x, e2y, e3x, e3y, l2, l3)
        worst = min(worst, min(min(jv, ja), min(jb, jc)))
    return worst


@njit(cache=True)
def _half_turn(
    ux: float, uy: float, z1x: float, z1y: float, z2x: float, z2y: float
) -> tuple[float, float]:
    """(cos, sin) of the Zhou-Shimada turn of u that makes it bisect the angle from z1 to z2.

    alpha1 is the angle from z1 clockwise up to u, alpha2 from u on to z2; the turn is
    (alpha2 - alpha1) / 2. As complex numbers arg(z1 z2 conj(u)^2) = alpha2 - alpha1, which lies
    in (-pi, pi) when both corners are convex, so the principal square root halves it.
    """
    px, py = z1x * z2x - z1y * z2y, z1x * z2y + z1y * z2x
    cx, cy = ux * ux - uy * uy, -2.0 * ux * uy
    wx, wy = px * cx - py * cy, px * cy + py * cx
    r = math.sqrt(wx * wx + wy * wy)
    if r <= 0.0:
        return 1.0, 0.0
    c2, s2 = wx / r, wy / r
    c = math.sqrt(0.5 * (1.0 + c2))
    if c > 0.5:
        return c, s2 / (2.0 * c)
    return c, math.copysign(math.sqrt(0.5 * (1.0 - c2)), s2)


@njit(cache=True)
def star_candidates(star: np.ndarray, pair: np.ndarray, k: int, out: np.ndarray) -> float:
    """Write the Laplacian and the angle-based displacement of v into ``out`` (2, 2).

    Returns the mean squared distance from v to its edge neighbours.
    """
    lx = ly = zx = zy = len2 = 0.0
    for i in range(k):
        ax, ay = star[i, STAR_AX], star[i, STAR_AY]
        lx += ax
        ly += ay
        len2 += ax * ax + ay * ay
        # at neighbour a: quad i's angle lies clockwise of a->v, quad pair[i]'s counter-clockwise
        j = pair[i]
        c, s = _half_turn(
            -ax, -ay, star[i, _BX] - ax, star[i, _BY] - ay, star[j, _BX] - ax, star[j, _BY] - ay
        )
        zx += ax - (c * ax - s * ay)
        zy += ay - (s * ax + c * ay)
    out[0, 0], out[0, 1] = lx / k, ly / k
    out[1, 0], out[1, 1] = zx / k, zy / k
    return len2 / k


@njit(cache=True)
def _better(w: float, mu: float, w_ref: float, mu_ref: float) -> bool:
    """True when the key (w, mu) improves on (w_ref, mu_ref) by more than the margin."""
    return w > w_ref + _EPS_KEY or (w >= w_ref and mu > mu_ref + _EPS_KEY)


@njit(cache=True)
def _relax_vertex(
    pts: np.ndarray,
    v: int,
    k: int,
    floor: float,
    star: np.ndarray,
    pair: np.ndarray,
    cand: np.ndarray,
) -> float:
    """Move v to its best accepted candidate; return the move relative to the local length."""
    vx, vy = pts[v, 0], pts[v, 1]
    w0, mu0 = _star_key(star, k, 0.0, 0.0)
    len2 = star_candidates(star, pair, k, cand)
    bw, bmu, bdx, bdy = w0, mu0, 0.0, 0.0
    sj_min = np.nan
    for i in range(2):
        for step in (1.0, 0.5):
            dx = (vx + step * cand[i, 0]) - vx
            dy = (vy + step * cand[i, 1]) - vy
            w, mu = _star_key(star, k, dx, dy)
            if not (w > 0.0 and _better(w, mu, w0, mu0)):
                continue
            # q <= scaled Jacobian, so the Jacobian test is needed only near the floor
            if w < floor + _EPS_SJ:
                if np.isnan(sj_min):
                    sj_min = min(_star_jacobian(star, k, 0.0, 0.0), floor)
                if _star_jacobian(star, k, dx, dy) < sj_min:
                    continue
            if _better(w, mu, bw, bmu):
                bw, bmu, bdx, bdy = w, mu, dx, dy
            break
    if bdx == 0.0 and bdy == 0.0:
        return 0.0
    pts[v, 0] = vx + bdx
    pts[v, 1] = vy + bdy
    return math.sqrt((bdx * bdx + bdy * bdy) / len2)


@njit(cache=True)
def _smooth_kernel(
    pts: np.ndarray,
    qf: np.ndarray,
    inc_ptr: np.ndarray,
    inc: np.ndarray,
    movable: np.ndarray,
    iterations: int,
    tol: float,
    floor: float,
) -> int:
    """Smooth ``pts`` in place (Gauss-Seidel sweeps over an active set); return the sweeps done."""
    n = pts.shape[0]
    kmax = 0
    for v in range(n):
        kmax = max(kmax, inc_ptr[v + 1] - inc_ptr[v])
    star = np.empty((kmax, STAR_COLS))
    ids = np.empty((kmax, 3), dtype=np.int64)
    pair = np.empty(kmax, dtype=np.int64)
    cand = np.empty((2, 2))
    active = movable.copy()
    touched = np.zeros(n, dtype=np.bool_)
    sweeps = 0
    while sweeps < iterations:
        sweeps += 1
        moved = False
        for v in range(n):
            lo, k = inc_ptr[v], inc_ptr[v + 1] - inc_ptr[v]
            if not active[v] or k == 0 or not gather_star(pts, qf, inc, lo, k, v, star, ids, pair):
                continue
            if _relax_vertex(pts, v, k, floor, star, pair, cand) > tol:
                moved = True
                touched[v] = True
                for i in range(k):
                    for j in range(3):
                        touched[ids[i, j]] = True
        if not moved:
            break
        for v in range(n):
            active[v] = touched[v] and movable[v]
            touched[v] = False
    return sweeps


# ---------------------------------------------------------------- numpy reference


def _smooth_reference(
    points: np.ndarray,
    quads: np.ndarray,
    fixed: np.ndarray | None = None,
    *,
    iterations: int = 10,
    tol: float = 1e-4,
) -> np.ndarray:
    """Plain-numpy version of :func:`smooth` (slow; for tests on small meshes)."""
    pts, qs, movable = prepare(points, quads, fixed)
    if len(qs) == 0 or iterations <= 0 or not movable.any():
        return pts
    stars: dict[int, list[list[int]]] = {}
    for quad in qs.tolist():
        for k in range(4):
            stars.setdefault(quad[k], []).append(
                [quad[(k + 1) % 4], quad[(k + 2) % 4], quad[(k + 3) % 4]]
            )
    closed = {v: _ref_closed_fan(s) for v, s in stars.items()}
    floor = float(scaled_jacobian_min(pts, qs).min())
    active = movable.copy()
    for _ in range(iterations):
        touched = np.zeros(len(pts), dtype=bool)
        for v in np.flatnonzero(active):
            if closed.get(v, False) and _ref_relax(pts, v, np.array(stars[v]), floor) > tol:
                touched[v] = True
                touched[np.array(stars[v]).ravel()] = True
        if not touched.any():
            break
        active = touched & movable
    return pts


def _ref_closed_fan(star: list[list[int]]) -> bool:
    """Whether the quads (v, a, b, c) of a star close exactly one fan of edges around v."""
    nexts = [a for a, _, _ in star]
    prevs = [c for _, _, c in star]
    return len(set(nexts)) == len(nexts) and sorted(nexts) == sorted(prevs)


def _ref_quality(pts: np.ndarray, star: np.ndarray, p: np.ndarray) -> tuple[float, float, float]:
    """(worst q, mean q, worst scaled Jacobian) of the star's quads with its centre at p."""
    ring = pts[star]
    corners = np.concatenate([np.broadcast_to(p, (len(star), 1, 2)), ring], axis=1)
    e = np.roll(corners, -1, axis=1) - corners
    e_in = np.roll(e, 1, axis=1)
    det = e_in[..., 0] * e[..., 1] - e_in[..., 1] * e[..., 0]
    l_in, l_out = (e_in**2).sum(-1), (e**2).sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.where(l_in + l_out > 0.0, 2.0 * det / (l_in + l_out), -1.0).min(axis=1)
        sj = np.where(l_in * l_out > 0.0, det / np.sqrt(l_in * l_out), -1.0)
    return float(q.min()), float(q.mean()), float(sj.min())


def _ref_candidates(pts: np.ndarray, v: int, star: np.ndarray) -> list[np.ndarray]:
    """Laplacian and angle-based (Zhou-Shimada) displacements of v."""
    a, b = pts[star[:, 0]] - pts[v], pts[star[:, 1]] - pts[v]
    # rotate v about each neighbour a until a-v bisects the angle b_i, a, b_j of its two quads
    pair = [int(np.flatnonzero(star[:, 2] == n)[0]) for n in star[:, 0]]
    u = -a[:, 0] - 1j * a[:, 1]
    z1 = (b[:, 0] - a[:, 0]) + 1j * (b[:, 1] - a[:, 1])
    z2 = (b[pair, 0] - a[:, 0]) + 1j * (b[pair, 1] - a[:, 1])
    w = z1 * z2 * np.conj(u) ** 2
    r = np.abs(w)
    turn = np.where(r > 0.0, np.sqrt(w / np.where(r > 0.0, r, 1.0)), 1.0)
    moved = turn * u
    angle_based = np.array([(a[:, 0] + moved.real).mean(), (a[:, 1] + moved.imag).mean()])
    return [a.mean(axis=0), angle_based]


def _ref_relax(pts: np.ndarray, v: int, star: np.ndarray, floor: float) -> float:
    """One vertex update of the reference; returns the move relative to the local length."""
    pv = pts[v].copy()
    w0, mu0, sj0 = _ref_quality(pts, star, pv)
    best, best_key = pv, (w0, mu0)
    for disp in _ref_candidates(pts, v, star):
        for step in (1.0, 0.5):
            p = pv + step * disp
            w, mu, sj = _ref_quality(pts, star, p)
            if w > 0.0 and sj >= min(sj0, floor) and _ref_better((w, mu), (w0, mu0)):
                if _ref_better((w, mu), best_key):
                    best, best_key = p, (w, mu)
                break
    pts[v] = best
    len2 = ((pts[star[:, 0]] - pv) ** 2).sum(axis=1).mean()
    return float(np.sqrt(((best - pv) ** 2).sum() / len2))


def _ref_better(key: tuple[float, float], ref: tuple[float, float]) -> bool:
    """The acceptance rule of :func:`_better`, on tuples."""
    return key[0] > ref[0] + _EPS_KEY or (key[0] >= ref[0] and key[1] > ref[1] + _EPS_KEY)
