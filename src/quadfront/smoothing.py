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

from .geometry import quad_rs
from .topology import boundary_vertex_mask

__all__ = ["optimize_worst", "smooth"]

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
    pts, qs, movable = _prepare(points, quads, fixed)
    if len(qs) == 0 or iterations <= 0 or not movable.any():
        return pts
    inc_ptr, inc = _incidence(qs, len(pts))
    floor = _worst_jacobian(pts, qs.ravel())
    _smooth_kernel(pts, qs.ravel(), inc_ptr, inc, movable, int(iterations), float(tol), floor)
    return pts


def _prepare(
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


def _corner_scaled_jacobian(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """(m, 4): cross(e1, e2) / (|e1| |e2|) at each corner of each quad (degenerate: -1)."""
    p = points[quads]
    e = np.roll(p, -1, axis=1) - p
    e_in = np.roll(e, 1, axis=1)
    det = e_in[..., 0] * e[..., 1] - e_in[..., 1] * e[..., 0]
    prod = (e_in**2).sum(-1) * (e**2).sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(prod > 0.0, det / np.sqrt(prod), -1.0)


def _scaled_jacobian_min(points: np.ndarray, quads: np.ndarray) -> np.ndarray:
    """Per quad, the minimum over corners of the scaled Jacobian (degenerate: -1)."""
    return _corner_scaled_jacobian(points, quads).min(axis=1)


def _incidence(quads: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR vertex -> incident corners: ``inc[inc_ptr[v]:inc_ptr[v + 1]]`` index ``quads.ravel()``.

    Corners come in quad order, so the kernel and the reference visit a star the same way.
    """
    flat = quads.ravel()
    inc = np.argsort(flat, kind="stable").astype(np.int64)
    inc_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat, minlength=n), out=inc_ptr[1:])
    return inc_ptr, inc


# ---------------------------------------------------------------- numba kernel
#
# A star is the incident quads (v, a, b, c) of v, counter-clockwise, stored per quad with
# coordinates relative to v: columns ax ay bx by cx cy, the fixed edges e1 = b - a, e2 = c - b,
# their squared lengths l1 l2, and the shape q of the corner at b (which v does not move).

_AX, _AY, _BX, _BY, _CX, _CY, _E1X, _E1Y, _E2X, _E2Y, _L1, _L2, _QB = range(13)
_NCOL = 13


@njit(cache=True)
def _shape(ex: float, ey: float, fx: float, fy: float, le: float, lf: float) -> float:
    """Shape q of the corner between incoming edge e and outgoing edge f (squared lengths given)."""
    s = le + lf
    if s <= 0.0:
        return -1.0
    return 2.0 * (ex * fy - ey * fx) / s


@njit(cache=True)
def _jacobian(ex: float, ey: float, fx: float, fy: float, le: float, lf: float) -> float:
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
            j = _jacobian(ex, ey, fx, fy, ex * ex + ey * ey, fx * fx + fy * fy)
            worst = min(worst, j)
    return worst


@njit(cache=True)
def _gather(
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
        star[i, _AX], star[i, _AY], star[i, _BX], star[i, _BY] = ax, ay, bx, by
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
        e0x, e0y = star[i, _AX] - dx, star[i, _AY] - dy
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
        e0x, e0y = star[i, _AX] - dx, star[i, _AY] - dy
        e3x, e3y = dx - star[i, _CX], dy - star[i, _CY]
        l0 = e0x * e0x + e0y * e0y
        l3 = e3x * e3x + e3y * e3y
        e1x, e1y, e2x, e2y = star[i, _E1X], star[i, _E1Y], star[i, _E2X], star[i, _E2Y]
        l1, l2 = star[i, _L1], star[i, _L2]
        jv = _jacobian(e3x, e3y, e0x, e0y, l3, l0)
        ja = _jacobian(e0x, e0y, e1x, e1y, l0, l1)
        jb = _jacobian(e1x, e1y, e2x, e2y, l1, l2)
        jc = _jacobian(e2x, e2y, e3x, e3y, l2, l3)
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
def _candidates(star: np.ndarray, pair: np.ndarray, k: int, out: np.ndarray) -> float:
    """Write the Laplacian and the angle-based displacement of v into ``out`` (2, 2).

    Returns the mean squared distance from v to its edge neighbours.
    """
    lx = ly = zx = zy = len2 = 0.0
    for i in range(k):
        ax, ay = star[i, _AX], star[i, _AY]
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
    len2 = _candidates(star, pair, k, cand)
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
    star = np.empty((kmax, _NCOL))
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
            if not active[v] or k == 0 or not _gather(pts, qf, inc, lo, k, v, star, ids, pair):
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
    pts, qs, movable = _prepare(points, quads, fixed)
    if len(qs) == 0 or iterations <= 0 or not movable.any():
        return pts
    stars: dict[int, list[list[int]]] = {}
    for quad in qs.tolist():
        for k in range(4):
            stars.setdefault(quad[k], []).append(
                [quad[(k + 1) % 4], quad[(k + 2) % 4], quad[(k + 3) % 4]]
            )
    closed = {v: _ref_closed_fan(s) for v, s in stars.items()}
    floor = float(_scaled_jacobian_min(pts, qs).min())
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


# ---------------------------------------------------------------- worst-quad optimisation

_OPT_DIRS = 16          # compass directions of the pattern search
_OPT_STEP0 = 0.25       # first step, relative to the vertex's local edge length
_OPT_STEP_MIN = 1e-4    # smallest step, relative likewise
_OPT_ITERS = 80         # pattern-search moves per vertex visit
_OPT_EDGE = 0.1         # no edge of a star shrinks below min(its shortest, this * local length)
_OPT_ASPECT = 8.0       # no quad of a star stretches beyond max(the star's first worst aspect, this)


def optimize_worst(
    points: np.ndarray,
    quads: np.ndarray,
    fixed: np.ndarray | None = None,
    *,
    threshold: float = 0.4,
    rings: int = 2,
    sweeps: int = 30,
    target: float = 0.5,
    key: str = "sj",
    sj_keep: float = 0.4,
) -> tuple[np.ndarray, int]:
    """Raise the quads whose scaled Jacobian is below ``threshold`` by max-min vertex moves.

    ``key="rs"`` raises the quads' squareness R^s (paper eq. 11: angles and edge-length
    ratio) the same way instead, no move taking a star's worst scaled Jacobian below
    min(its own, ``sj_keep``).

    The free vertices within ``rings`` vertex rings of those quads (not ``fixed``, their quads
    closing one fan around them) are visited Gauss-Seidel. Each starts from the best of its
    Laplacian and angle-based positions (full and half steps) and goes on by a compass
    pattern search (16 directions turned a little every sweep, steps from a quarter of its
    local edge length down to 1e-4 of it). The key of a position is the worst scaled Jacobian
    over all corners of the vertex's quads, ties going to the smaller penalty
    sum((target - sj)^2) over the corners below ``target`` (when the worst corner is held by
    another vertex too, easing its neighbours lets that vertex move next). A position is
    taken only when its worst is no lower than the current one and no edge of the star gets
    shorter than min(its shortest, 0.1 local lengths); a vertex moves only when the worst grows
    or the penalty drops by 0.1 %, and is visited again only when a vertex of its quads moved.
    So the worst scaled Jacobian of each star, hence of the mesh, never decreases, and since
    a moved star keeps filling its fixed outer polygon with convex quads, a valid mesh stays
    valid. Quads with a corner no move can change (its vertex and both neighbours
    immovable) under the threshold are left out; the second ring is used only around the
    quads still below it. Everything is relative to the local edge length, so scale and
    offset do not matter. Returns (new points, number of quads below the threshold that
    ended above it).
    """
    if key not in ("sj", "rs"):
        raise ValueError(f"key must be 'sj' or 'rs', got {key!r}")
    pts, qs, movable = _prepare(points, quads, fixed)
    if len(qs) == 0:
        return pts, 0
    rs = key == "rs"

    def measure(p):
        if rs:
            from .quality import per_quad_rs

            return per_quad_rs(p, qs)
        return _scaled_jacobian_min(p, qs)

    n = len(pts)
    bad0 = measure(pts) < threshold
    if not bad0.any():
        return pts, 0
    movable &= ~boundary_vertex_mask(qs, n)
    # a corner whose three vertices all stay put bounds its quad: skip the hopeless quads
    bad0 &= _fixed_corner_bound(pts, qs, movable, rs) >= threshold
    if not bad0.any():
        return pts, 0
    inc_ptr, inc = _incidence(qs, n)
    qf = qs.ravel()
    bad = bad0
    for ring in range(1, rings + 1):
        sel = np.zeros(n, dtype=bool)
        sel[qs[bad].ravel()] = True
        for _ in range(ring - 1):
            sel[qs[sel[qs].any(axis=1)].ravel()] = True
        order = np.flatnonzero(sel & movable).astype(np.int64)
        if len(order):
            _optimize_kernel(pts, qf, inc_ptr, inc, order, int(sweeps), float(target), rs,
                             float(sj_keep))
        bad = measure(pts) < threshold
        if not bad.any():
            break
    return pts, int((bad0 & ~bad).sum())


def _fixed_corner_bound(pts: np.ndarray, qs: np.ndarray, movable: np.ndarray,
                        rs: bool = False) -> np.ndarray:
    """Per quad, the worst scaled Jacobian of its corners that no vertex move changes (their
    vertex and both neighbours immovable); +inf when every corner can change. ``rs``: the
    bound such a corner of angle t puts on R^s instead, cbrt(min(t, 90) / 90 (2 - max(t,
    90) / 90))."""
    if rs:
        from .quality import _corner_angles, _corners

        t = _corner_angles(*_corners(pts, qs)[:2]).T / 90.0     # (m, 4), in right angles
        bound = np.cbrt(np.clip(np.minimum(t, 1.0) * (2.0 - np.maximum(t, 1.0)), 0.0, None))
    else:
        bound = _corner_scaled_jacobian(pts, qs)
    m = movable[qs]
    still = ~(m | np.roll(m, 1, axis=1) | np.roll(m, -1, axis=1))
    return np.where(still, bound, np.inf).min(axis=1)


@njit(cache=True)
def _star_eval(
    pts: np.ndarray, qf: np.ndarray, inc: np.ndarray, lo: int, k: int, v: int, dx: float,
    dy: float, target: float, cx: np.ndarray, cy: np.ndarray, cq: np.ndarray,
    rs: bool = False,
) -> tuple[float, float, float, float, float]:
    """(key, penalty, shortest edge, worst aspect ratio, worst scaled Jacobian) of the quads
    of v with v displaced by (dx, dy); coordinates relative to v. The key is the worst scaled
    Jacobian over the corners and the penalty the sum of (target - scaled Jacobian)^2 over
    those below ``target``; with ``rs`` both are taken over the quads' squareness R^s
    (paper eq. 11, ``geometry.quad_rs``; ``cq`` a (4, 2) scratch) instead."""
    vx, vy = pts[v, 0], pts[v, 1]
    worst = np.inf
    pen = 0.0
    emin = np.inf
    amax = 1.0
    rworst = np.inf
    rpen = 0.0
    for i in range(k):
        f = inc[lo + i]
        base = f - f % 4
        for j in range(4):
            o = qf[base + j]
            if o == v:
                cx[j], cy[j] = dx, dy
            else:
                cx[j], cy[j] = pts[o, 0] - vx, pts[o, 1] - vy
        qlo, qhi = np.inf, 0.0
        for j in range(4):
            jp, jn = (j + 3) % 4, (j + 1) % 4
            ex, ey = cx[j] - cx[jp], cy[j] - cy[jp]
            fx, fy = cx[jn] - cx[j], cy[jn] - cy[j]
            le, lf = ex * ex + ey * ey, fx * fx + fy * fy
            sj = _jacobian(ex, ey, fx, fy, le, lf)
            worst = min(worst, sj)
            emin = min(emin, lf)
            qlo, qhi = min(qlo, lf), max(qhi, lf)
            if sj < target:
                pen += (target - sj) * (target - sj)
        if qlo > 0.0:
            amax = max(amax, math.sqrt(qhi / qlo))
        else:
            amax = np.inf
        if rs:
            for j in range(4):
                cq[j, 0], cq[j, 1] = cx[j], cy[j]
            r = quad_rs(cq)
            rworst = min(rworst, r)
            if r < target:
                rpen += (target - r) * (target - r)
    if rs:
        return rworst, rpen, math.sqrt(emin), amax, worst
    return worst, pen, math.sqrt(emin), amax, worst


@njit(cache=True)
def _opt_better(w: float, pn: float, w_ref: float, pn_ref: float) -> bool:
    """Whether (worst, penalty) beats the reference: a larger worst, or the same worst and a
    smaller penalty (which gives the neighbours room when the worst itself is stuck)."""
    return w > w_ref + 1e-9 or (w >= w_ref and pn < pn_ref - 1e-15)


@njit(cache=True)
def _optimize_kernel(
    pts: np.ndarray, qf: np.ndarray, inc_ptr: np.ndarray, inc: np.ndarray, order: np.ndarray,
    sweeps: int, target: float, rs: bool = False, sj_keep: float = 0.0,
) -> int:
    """Max-min pattern search of the vertices ``order`` (in place); returns the vertices moved.

    ``rs``: the key is the squareness R^s, and no move takes a star's worst scaled Jacobian
    below min(its own, ``sj_keep``)."""
    n = pts.shape[0]
    active = np.zeros(n, dtype=np.bool_)
    inset = np.zeros(n, dtype=np.bool_)
    for v in order:
        active[v] = True
        inset[v] = True
    kmax = 0
    for v in order:
        kmax = max(kmax, inc_ptr[v + 1] - inc_ptr[v])
    ids = np.empty((kmax, 3), dtype=np.int64)
    pair = np.empty(kmax, dtype=np.int64)
    star = np.empty((kmax, _NCOL))
    cx = np.empty(4)
    cy = np.empty(4)
    cq = np.empty((4, 2))
    cand = np.empty((2, 2))
    cdir = np.empty(_OPT_DIRS)
    sdir = np.empty(_OPT_DIRS)
    acap0 = np.zeros(n)
    moves = 0
    for s in range(sweeps):
        moved = False
        # the compass turns between sweeps so a ridge between two directions is not missed
        off = 0.3819660112501051 * s * 2.0 * math.pi / _OPT_DIRS
        for d in range(_OPT_DIRS):
            a = off + 2.0 * math.pi * d / _OPT_DIRS
            cdir[d], sdir[d] = math.cos(a), math.sin(a)
        for v in order:
            if not active[v]:
                continue
            active[v] = False
            lo, k = inc_ptr[v], inc_ptr[v + 1] - inc_ptr[v]
            if k == 0 or not _gather(pts, qf, inc, lo, k, v, star, ids, pair):
                continue
            h2 = 0.0
            for i in range(k):
                h2 += star[i, _AX] ** 2 + star[i, _AY] ** 2
            h = math.sqrt(h2 / k)
            w0, p0, e0, a0, s0 = _star_eval(pts, qf, inc, lo, k, v, 0.0, 0.0, target, cx, cy,
                                            cq, rs)
            smin = min(s0, sj_keep) if rs else -np.inf
            emin = min(e0, _OPT_EDGE * h)
            if acap0[v] == 0.0:          # the cap is set by the star as it was first seen
                acap0[v] = max(a0, _OPT_ASPECT)
            acap = acap0[v]
            bx, by, bw, bp = 0.0, 0.0, w0, p0
            # jump candidates first: the Laplacian and the angle-based positions of smoothing
            _candidates(star, pair, k, cand)
            for i in range(2):
                for frac in (1.0, 0.5):
                    tx, ty = frac * cand[i, 0], frac * cand[i, 1]
                    w, pn, e, a, sw = _star_eval(pts, qf, inc, lo, k, v, tx, ty, target, cx, cy,
                                                 cq, rs)
                    if w >= w0 and e >= emin and a <= acap and sw >= smin and \
                            _opt_better(w, pn, bw, bp):
                        bx, by, bw, bp = tx, ty, w, pn
            step = _OPT_STEP0 * h
            it = 0
            while step > _OPT_STEP_MIN * h and it < _OPT_ITERS:
                it += 1
                gx, gy, gw, gp = bx, by, bw, bp
                for d in range(_OPT_DIRS):
                    tx, ty = bx + step * cdir[d], by + step * sdir[d]
                    w, pn, e, a, sw = _star_eval(pts, qf, inc, lo, k, v, tx, ty, target, cx, cy,
                                                 cq, rs)
                    if w < w0 or e < emin or a > acap or sw < smin:
                        continue
                    if _opt_better(w, pn, gw, gp):
                        gx, gy, gw, gp = tx, ty, w, pn
                if gx != bx or gy != by:
                    bx, by, bw, bp = gx, gy, gw, gp
                else:
                    step *= 0.5
            if (bw > w0 + 1e-6 or bp < p0 * (1.0 - 1e-3)) and bw > 0.0:
                pts[v, 0] += bx
                pts[v, 1] += by
                moves += 1
                moved = True
                for i in range(k):
                    for j in range(3):
                        u = ids[i, j]
                        if inset[u]:
                            active[u] = True
        if not moved:
            break
    return moves
