"""Repair after smoothing: the worst quads re-split with a neighbour or their patch re-meshed.

``improve_worst`` visits the quads below a threshold (scaled Jacobian, or squareness R^s),
worst first. Its candidates: the quad and an edge neighbour re-split as a hexagon (``_swap``:
two or three quads, or the four-quad ladder below a flat boundary corner), and the patches of
one to three vertex rings around the quad, their hole re-advanced from a fresh start
(``engine.closure.advance_patch``, rules policy). The best candidate replaces the quads
when it beats them by a margin. The post-processing pipeline (``improve.pipeline``) runs it
after smoothing and again on the squareness of what is left.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..engine.closure import advance_patch, close_remaining, hexagon_split, loop_sizes, union_hexagon
from ..engine.splits import corner_sines, min_sj
from ..errors import MeshingError
from ..quality import per_quad_rs, per_quad_scaled_jacobian
from ..topology import boundary_vertex_mask, chain_loops, hole_boundary, unique_edges, valence
from ..optimize import fixed_corner_bound, optimize_worst
from ..smoothing import smooth

__all__ = ["improve_worst"]


PATCH_SIZE_CELLS = 200
"""Size-field grid (cells a side) of a re-meshed patch: a few dozen seeds need no more."""


RS_PATCHES = 4
"""``improve_worst(key="rs")`` re-meshes at most this many patches plus one per 1000 quads
(and judges at most as many quads below ``SJ_RELAXED`` relaxed)."""


SJ_RELAXED = 0.2
"""A quad below this scaled Jacobian has its patch candidates judged as they will end up
(``_repatch(relaxed=True)``): a flat boundary vertex closed off by one quad (sin 170 degrees
= 0.17) is re-advanced into raw quads no better than it, which smoothing then fixes."""


REPATCH_MAX_LOOP = 64
"""A quality patch whose hole has more boundary edges than this is not re-meshed.

Three vertex rings around a quad of a regular mesh leave a hole of 28 edges; far longer
holes only come from strongly graded or irregular meshes, where the rings grow quickly and
a re-advance (whose work grows with the square of the hole's boundary) would dominate the
whole run. The cap makes every re-mesh O(1), so ``improve_worst`` stays linear in the
number of bad quads."""


LADDER_FLAT = math.radians(150.0)


def improve_worst(points: np.ndarray, quads: np.ndarray, region: np.ndarray, fixed: np.ndarray,
                  policy, *, threshold: float = 0.3, max_patches: int = 2000, rings: int = 3,
                  key: str = "sj"):
    """Re-mesh the patch around each quad whose scaled Jacobian is below ``threshold``.

    Candidates: the quad and an edge neighbour re-split as a hexagon (``_swap``; the ladder
    only below a flat corner and, short of the threshold, only when it adds no EP), and the
    patches of the quads within one, two, three vertex rings (same region) whose hole is
    meshed again by the advancing front from a fresh start. Rings beyond the first are
    tried while the threshold is not reached, for at most about as many quads in all as the
    mesh has, and not when the quad's worst corner is a fixed corner too sharp for the
    threshold. The worst quads below ``SJ_RELAXED`` (at most ``RS_PATCHES`` + 1 per 1000
    quads, not those a sharp fixed corner holds) have their patch candidates judged as they
    will end up (``_repatch(relaxed=True)``). The best candidate is kept when its worst scaled
    Jacobian beats the old one by 0.05. Fixed (boundary) vertices stay where they are.
    Points are in normalised coordinates (the patches are re-advanced by the engine).
    Returns (points, quads, region, number of patches replaced).

    ``key="rs"`` does the same for the quads whose squareness R^s (paper eq. 11) is below
    ``threshold``: ring patches only, each candidate's leftover loops closed and the candidate
    smoothed and optimised inside its hole before it is judged (``_repatch(relaxed=True)``), kept
    when its worst R^s beats the old patch's by 0.05 and its worst scaled Jacobian is at least
    min(the old patch's, 0.3); not for quads a fixed corner keeps
    below the threshold, and for at most ``RS_PATCHES`` + 1 per 1000 quads.
    """
    rp = _Repatcher(points, quads, region, fixed, threshold, key == "rs", policy)
    bad = rp.worst(max_patches)
    if not len(bad):
        return points, quads, region, 0
    rp.start()
    for qi in bad:
        if rp.touched[qi]:
            continue
        best = rp.swap_candidate(qi)
        reach, relax = rp.reach(qi, rings)
        best = rp.ring_candidates(qi, best, reach, relax)
        if best is not None:
            rp.replace(qi, best)
    if not rp.replaced:
        return points, quads, region, 0
    return rp.result()


class _Repatcher:
    """One ``improve_worst`` pass: the mesh, its vertex -> quads index, the quads replaced or
    touched so far, the budgets of larger and relaxed patches, and the replacements."""

    def __init__(self, points, quads, region, fixed, threshold, rs_key, policy):
        self.points, self.quads, self.region, self.fixed = points, quads, region, fixed
        self.policy = policy
        self.threshold, self.rs_key = threshold, rs_key
        self.sj = per_quad_scaled_jacobian(points, quads)
        self.score = per_quad_rs(points, quads) if rs_key else self.sj
        self.n = len(points)

    def start(self):
        """The vertex -> quads index and the bookkeeping (only when some quad is visited)."""
        quads, n = self.quads, self.n
        order = np.argsort(quads.ravel(), kind="stable")
        self.starts = np.searchsorted(quads.ravel()[order], np.arange(n + 1))
        order //= 4                # the corners' quads, in place (one array of 4m, not two)
        self.vq = order
        self.alive = np.ones(len(quads), bool)
        self.touched = np.zeros(len(quads), bool)
        self.new_pts: list[np.ndarray] = []
        self.new_quads: list[np.ndarray] = []
        self.new_region: list[int] = []
        self.replaced = 0
        self.base = n
        # quads re-meshed in patches beyond the first ring, at most about the mesh's size (the
        # work stays linear on meshes with many bad quads: slivers of sharp inputs)
        self.budget = len(quads)
        self.relaxed_left = RS_PATCHES + len(quads) // 1000
        self.lazy: dict = {}
        self.acc = np.zeros(n)     # hole_bounds' per-vertex scratch (left zero)

    def worst(self, max_patches):
        """The quads to visit, worst first."""
        score, quads = self.score, self.quads
        bad = np.argsort(score)
        bad = bad[score[bad] < self.threshold][:max_patches]
        if self.rs_key and len(bad):
            # not the quads a fixed corner keeps below the threshold (sharp input corners), and
            # a few per mesh: a paper-style polygon with sub-degree corners has thousands
            bound = fixed_corner_bound(self.points, quads[bad], ~self.fixed, rs=True)
            bad = bad[bound >= self.threshold][:RS_PATCHES + len(quads) // 1000]
        return bad

    def valence(self):
        if not self.lazy:
            self.lazy["val"] = valence(self.quads, self.n)
            self.lazy["bnd"] = boundary_vertex_mask(self.quads, self.n) | self.fixed
        return self.lazy["val"], self.lazy["bnd"]

    def acceptable(self, w, old, q_old, q_new):
        # a swap better by a margin; a ladder (two new vertices of valence 3) below the
        # threshold only when it adds no extraordinary point
        if w <= old + 0.05:
            return False
        return w >= self.threshold or len(q_new) < len(q_old) + 2 or \
            _ep_delta(q_old, q_new, *self.valence(), self.n) <= 0

    def swap_candidate(self, qi):
        """(new points, quads, worst, quads gone) of the best acceptable swap, or None."""
        if self.rs_key:
            return None
        swap = _swap(self.points, self.quads, self.region, self.alive, self.touched, self.vq,
                     self.starts, qi, (self.acc, float(self.sj[qi]) + 0.05))
        if swap is not None:
            gone = np.array([qi, swap[0]])
            if self.acceptable(swap[2], float(self.sj[qi]), self.quads[gone], swap[1]):
                return (swap[3], swap[1], swap[2], gone)
        return None

    def reach(self, qi, rings):
        """(vertex rings to try, whether the candidates are judged relaxed) for quad qi."""
        # patches of one, two, three vertex rings around the quad: a larger hole gives the
        # front room to move the quad's irregularity (a flat boundary vertex closed by one
        # quad, a sliver where two fronts met) inside, where it costs an interior EP only
        # a quad whose worst corner sits in a fixed corner too sharp to reach the threshold
        # cannot be fixed by a larger patch: one ring only
        points, quads, vq, starts = self.points, self.quads, self.vq, self.starts
        k = _worst_corner(points, quads[qi])
        v = int(quads[qi][k])
        reach = rings if self.budget > 0 else 1
        if not self.rs_key and self.fixed[v] and \
                _corner_total(points, quads, vq[starts[v]:starts[v + 1]], v) \
                < math.asin(min(self.threshold, 1.0)):
            reach = 1
        # candidates judged as they will end up (leftover loops closed, smoothed and optimised
        # inside the hole: ``_repatch(relaxed=True)``) for the squareness key, and for the
        # worst few quads below SJ_RELAXED (a budget: a paper-style polygon has thousands of
        # slivers at its corners)
        relax_sj = not self.rs_key and float(self.sj[qi]) < SJ_RELAXED and reach > 1 and \
            self.relaxed_left > 0
        if relax_sj:
            self.relaxed_left -= 1
        return reach, relax_sj

    def ring_candidates(self, qi, best, reach, relax_sj):
        """The best of ``best`` and the re-meshed patches of 1..``reach`` rings around qi."""
        points, quads, region, vq, starts = self.points, self.quads, self.region, self.vq, \
            self.starts
        verts = {int(v) for v in quads[qi]}
        patch = np.zeros(0, np.int64)
        for _ring in range(reach):
            if best is not None and best[2] >= self.threshold:
                break
            grown = np.unique(np.concatenate([vq[starts[v]:starts[v + 1]] for v in verts]))
            grown = grown[(region[grown] == region[qi]) & self.alive[grown] & ~self.touched[grown]]
            if qi not in grown or len(grown) == len(patch):
                break
            patch = grown
            if _ring:
                self.budget -= len(patch)
            verts = {int(v) for v in quads[patch].ravel()}
            old = float(self.score[patch].min())
            if self.hopeless(patch, old):
                continue
            cand = _repatch(points, quads, patch, self.fixed, self.n, self.policy,
                            self.rs_key or relax_sj)
            if cand is None:
                continue
            if self.rs_key:
                if cand[2] < min(float(self.sj[patch].min()), 0.3):
                    continue
                w = float(per_quad_rs(np.vstack([points, cand[0]]), cand[1]).min())
                cand = (cand[0], cand[1], w)
            if (best is None or cand[2] > best[2]) and cand[2] > old + 0.05:
                best = (cand[0], cand[1], cand[2], patch)
        return best

    def hopeless(self, patch, old):
        """True when no re-mesh of the patch's hole can win (``hole_bounds``): its sharpest
        hole corner caps the new worst below ``old`` + 0.05 (or, ``rs_key``, below the scaled
        Jacobian a candidate must keep). Such a candidate is not re-advanced: on a polygon
        with sub-degree corners most patches touch one (random_n100: 2,821 of 3,172)."""
        sj_cap, rs_cap = hole_bounds(self.points, self.quads, patch, self.acc)
        if self.rs_key:
            return rs_cap + 1e-9 <= old + 0.05 or \
                sj_cap + 1e-9 < min(float(self.sj[patch].min()), 0.3)
        return sj_cap + 1e-9 <= old + 0.05

    def replace(self, qi, best):
        """Replace the quads ``best`` removes by its quads (new vertices renumbered)."""
        newp, q, _, gone = best
        n = self.n
        if self.lazy:
            _ep_delta(self.quads[gone], q, self.lazy["val"], self.lazy["bnd"], n, apply=True)
        # renumber the patch's new vertices into the global list
        q = q.copy()
        isnew = q >= n
        q[isnew] = q[isnew] - n + self.base
        self.base += len(newp)
        self.new_pts.append(newp)
        self.new_quads.append(q)
        self.new_region.extend([int(self.region[qi])] * len(q))
        self.alive[gone] = False
        self.touched[gone] = True
        self.replaced += 1

    def result(self):
        points = np.vstack([self.points] + self.new_pts)
        quads = np.vstack([self.quads[self.alive]] + self.new_quads)
        region = np.concatenate([self.region[self.alive],
                                 np.array(self.new_region, self.region.dtype)])
        return points, quads, region, self.replaced


def _repatch(points, quads, patch, fixed, n, policy, relaxed=False):
    """Best re-mesh of the hole the quads ``patch`` leave: hexagon split or fresh advance
    (with the bound ``policy``).

    ``relaxed``: the loops the fresh advance leaves are closed by their cheap closures
    (``close_remaining(cheap=True)``: hexagon split, own quad, hexagon merge; a candidate
    with a loop they cannot close is dropped), and the candidate is smoothed and max-min
    optimised inside the hole before it is judged. Returns (new points, quads, worst scaled
    Jacobian) or None.
    """
    if len(patch) > REPATCH_MAX_LOOP ** 2 // 16:
        return None   # as many quads as a compact hole of REPATCH_MAX_LOOP edges holds
    edges = hole_boundary(quads[patch], np.zeros(0, np.int64))
    loops = chain_loops(edges, points)
    if loops is None or len(loops) != 1 or len(loops[0]) % 2 or len(loops[0]) > REPATCH_MAX_LOOP:
        return None
    loop = loops[0]
    if len(set(loop.tolist())) != len(loop):
        return None
    if any(fixed[v] for v in set(quads[patch].ravel().tolist()) - set(loop.tolist())):
        return None   # a fixed vertex inside the patch (a pinned embedded point) stays
    best = None
    if len(loop) == 6:
        hx = hexagon_split(points, loop)
        if hx is not None:
            best = (hx[0], hx[1], hx[2])
    sizes = loop_sizes(points, [loop])
    try:
        res = advance_patch(points, [loop], fixed, sizes,   # bool: read as 0 / 1
                            float(sizes[loop].max()), policy, PATCH_SIZE_CELLS)
    except Exception:  # a patch that cannot be re-advanced keeps its quads
        res = None
    done = None                        # (points, quads) of the hole, closed
    if res is not None and not res.remaining:
        done = res.points, res.quads
    elif relaxed and res is not None:
        # loops the fresh advance left (small ones, mostly), closed inside the hole by the
        # cheap closures only: the re-advances and splits of the engine's own leftovers cost
        # up to a second per candidate on sliver-rich meshes (random_n32: 24 of its 29 s)
        # and their quads rarely win
        bnd = np.zeros(len(res.points), np.int64)
        bnd[:n] = 1
        try:
            done = close_remaining(res.points, res.quads, res.remaining, bnd,
                                   float(sizes[loop].max()), {}, policy=policy, cheap=True,
                                   size_cells=PATCH_SIZE_CELLS)[:2]
        except MeshingError:
            pass
    if done is not None and len(done[1]):
        newp = _relaxed(*done, n) if relaxed else done[0][n:]
        w = min_sj(np.vstack([points, newp]), done[1])
        if best is None or w > best[2]:
            best = (newp, done[1], w)
    return best


def hole_bounds(points: np.ndarray, quads: np.ndarray, patch: np.ndarray,
                acc: np.ndarray) -> tuple[float, float]:
    """Upper bounds of the worst scaled Jacobian and of the worst squareness R^s of any
    valid re-mesh of the hole the quads ``patch`` leave (its boundary vertices kept).

    At a hole vertex whose patch corners sum to an angle t, the new quads split t, so one
    of them has a corner of at most t there: its scaled Jacobian is at most sin t, its R^s at
    most cbrt(t / 90 degrees) (R^s = cbrt(min angle / 90 (2 - max angle / 90) min l / max l),
    each factor at most 1 but the first), when t is at most 90 degrees. ``acc`` (one float
    per vertex, zero) is scratch and left zero."""
    t = _smallest_corner_sum(points, quads, np.asarray(patch, np.int64), acc)
    if t >= 0.5 * math.pi:
        return 1.0, 1.0
    return math.sin(t), (t / (0.5 * math.pi)) ** (1.0 / 3.0)


@njit(cache=True)
def _smallest_corner_sum(points, quads, patch, acc):
    """The smallest sum, over the vertices of the quads ``patch``, of their corner angles
    at the vertex (an interior vertex of the patch: 2 pi; ``acc`` scratch, left zero); +inf
    when a corner is not strictly convex (the sums are then no hole's angles)."""
    convex = True
    for qi in patch:
        for k in range(4):
            v = quads[qi, k]
            a = quads[qi, (k + 3) % 4]
            b = quads[qi, (k + 1) % 4]
            ax = points[a, 0] - points[v, 0]
            ay = points[a, 1] - points[v, 1]
            bx = points[b, 0] - points[v, 0]
            by = points[b, 1] - points[v, 1]
            cr = bx * ay - by * ax
            convex = convex and cr > 0.0
            acc[v] += math.atan2(cr, ax * bx + ay * by)
    best = np.inf
    for qi in patch:
        for k in range(4):
            best = min(best, acc[quads[qi, k]])
    for qi in patch:
        for k in range(4):
            acc[quads[qi, k]] = 0.0
    return best if convex else np.inf


def _relaxed(points, quads, n):
    """The new vertices (ids >= n) of a re-meshed hole, smoothed and max-min optimised
    inside it (the hole's own vertices stay): a candidate is judged as it will end up."""
    ids = np.unique(quads)
    local = np.searchsorted(ids, quads)
    fixed = ids < n
    if fixed.all():
        return points[n:]
    p = smooth(points[ids], local, fixed)
    p, _ = optimize_worst(p, local, fixed)
    out = points[n:].copy()
    new = ids[~fixed]
    out[new - n] = p[~fixed]
    return out


def _swap(points, quads, region, alive, touched, vq, starts, qi, floor=None):
    """Best re-split of quad qi and one edge neighbour as a hexagon (the quad 'diagonal swap').

    The four-quad ladder is tried only when qi has a flat corner (over ``LADDER_FLAT``) at a
    vertex of no other quad: a boundary vertex the quad closes off although the boundary is
    nearly straight there, which no two- or three-quad split can give a second quad.
    ``floor`` (``hole_bounds``' scratch, a worst scaled Jacobian): a neighbour whose hexagon
    cannot be split above it is not tried (it could not be accepted). Returns (neighbour,
    quads, worst scaled Jacobian of the pair's replacement, new points) or None.
    """
    q = [int(v) for v in quads[qi]]
    k = _max_angle(points, quads[qi])
    v = q[k[1]]
    ladder = k[0] > LADDER_FLAT and starts[v + 1] - starts[v] == 1
    best = None
    for k in range(4):
        a, b = q[k], q[(k + 1) % 4]
        cand = sorted(set(vq[starts[a]:starts[a + 1]].tolist())
                      & set(vq[starts[b]:starts[b + 1]].tolist()))
        for nb in cand:
            if nb == qi or not alive[nb] or touched[nb] or region[nb] != region[qi]:
                continue
            hexa = union_hexagon(q, k, [int(v) for v in quads[nb]])
            if hexa is None or floor is not None and \
                    hole_bounds(points, quads, np.array([qi, nb]), floor[0])[0] + 1e-9 <= floor[1]:
                continue
            hx = hexagon_split(points, hexa, ladder=ladder)
            if hx is not None and (best is None or hx[2] > best[2]):
                best = (int(nb), hx[1], hx[2], hx[0])
    return best


def _max_angle(points: np.ndarray, q: np.ndarray) -> tuple[float, int]:
    """The largest corner angle of quad q (radians) and its corner index (the first one)."""
    return _max_angle_kernel(points, np.asarray(q, np.int64))


@njit(cache=True)
def _max_angle_kernel(points, q):
    best, kb = -1.0, 0
    for k in range(4):
        v, a, b = q[k], q[(k + 3) % 4], q[(k + 1) % 4]
        ax = points[a, 0] - points[v, 0]
        ay = points[a, 1] - points[v, 1]
        bx = points[b, 0] - points[v, 0]
        by = points[b, 1] - points[v, 1]
        ang = math.atan2(abs(ax * by - ay * bx), ax * bx + ay * by)
        if ang > best:
            best, kb = ang, k
    return best, kb


def _ep_delta(q_old, q_new, val, on_bnd, n, apply=False) -> int:
    """Change in the number of interior vertices of valence != 4 when the quads ``q_old``
    are replaced by ``q_new`` (new vertices: ids >= n); ``apply`` updates ``val``."""
    eo, en = _edge_set(q_old), _edge_set(q_new)
    d: dict[int, int] = {}
    for a, b in eo - en:
        d[a] = d.get(a, 0) - 1
        d[b] = d.get(b, 0) - 1
    for a, b in en - eo:
        d[a] = d.get(a, 0) + 1
        d[b] = d.get(b, 0) + 1
    delta = 0
    for v, dv in d.items():
        if v >= n:
            delta += int(dv != 4)
        elif not on_bnd[v]:
            delta += int(val[v] + dv != 4) - int(val[v] != 4)
            if apply:
                val[v] += dv
    return delta


def _edge_set(quads: np.ndarray) -> set:
    """The distinct undirected edges (low id first) of ``quads``."""
    edges, _ = unique_edges(quads, int(np.max(quads)) + 1)
    return {(int(a), int(b)) for a, b in edges}


def _worst_corner(points: np.ndarray, q: np.ndarray) -> int:
    """Index of the corner of quad q with the smallest scaled Jacobian."""
    return int(np.argmin(corner_sines(points[q])))


def _corner_total(points: np.ndarray, quads: np.ndarray, around: np.ndarray, v: int) -> float:
    """Sum of the corner angles at vertex v of the quads ``around`` it (radians)."""
    tot = 0.0
    for q in quads[around]:
        k = int(np.nonzero(q == v)[0][0])
        a = points[q[(k + 3) % 4]] - points[v]
        b = points[q[(k + 1) % 4]] - points[v]
        tot += math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(a @ b))
    return tot
