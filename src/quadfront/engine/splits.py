"""Splits of a polygon into quads through its constrained Delaunay triangles, and of a small
loop by a pillow: the constructions that never need the advancing front.

- ``region_split`` / ``region_split_fine``: a whole region, its coarse (every other seed) or
  fine (every seed) triangles each split into three quads around the centroid; meshing uses
  it for a region whose leftover loops no closure can close.
- ``triangle_split``: the same on one even loop (both parities tried).
- ``parity_split`` / ``local_split``: a hole (a loop grown by rings of quads only as far as
  needed) filled with its edges kept whole, interior Steiner points only.
- ``pillow``: a four- or six-edge loop filled with an inner copy joined by a ring of quads.

Every result is checked (strictly convex quads) before it is returned.
"""
from __future__ import annotations


import numpy as np
from numba import njit

from ..topology import chain_loops, hole_boundary, quads_within
from .measures import _min_sj_kernel, _ring_worst, corner_cross, corner_sines, min_sj  # noqa: F401

__all__ = ["corner_sines", "local_split", "min_sj", "parity_split", "pillow", "region_split",
           "region_split_fine", "triangle_split", "untangle_points"]


def _cdt(points: np.ndarray, loops: list[np.ndarray], distinct: bool = False):
    """CCW triangles (vertex id triples) of the constrained Delaunay triangulation of the
    polygon with holes ``loops`` on its own vertices, or None when the polygon is not valid,
    a triangle corner is not a loop vertex, or (``distinct``) two loop vertices coincide."""
    import shapely

    poly = shapely.Polygon(points[loops[0]], [points[lp] for lp in loops[1:]])
    if not poly.is_valid or poly.area <= 0:
        return None
    key = {tuple(points[v]): int(v) for lp in loops for v in lp}
    if distinct and len(key) != sum(len(lp) for lp in loops):
        return None
    parts = shapely.get_parts(shapely.constrained_delaunay_triangles(poly))
    if not len(parts):
        return []
    if np.any(shapely.get_num_coordinates(parts) != 4):
        return None   # not closed triangles (never seen)
    tris = []
    for xy in shapely.get_coordinates(parts).reshape(-1, 4, 2)[:, :3].tolist():
        try:
            ids = [key[tuple(p)] for p in xy]
        except KeyError:
            return None
        (x0, y0), (x1, y1), (x2, y2) = xy
        # the sign of polygon_area(xy): its shoelace terms, summed in numpy's order
        area2 = ((x0 * y1 - x1 * y0) + (x1 * y2 - x2 * y1)) + (x2 * y0 - x0 * y2)
        tris.append(ids[::-1] if area2 < 0 else ids)
    return tris


def _convex_ok(points: np.ndarray, quads: np.ndarray, tol: float = 1e-4) -> bool:
    cr, ln = corner_cross(points[quads])
    return bool(np.all(cr > tol * ln))


def _split_triangles(points: np.ndarray, loops: list[np.ndarray], mid_of: dict, tol: float,
                     untangle: bool = False):
    """Quads of the polygon with holes ``loops``: its constrained Delaunay triangles, each
    split into three quads around its centroid (always convex for a proper triangle).

    ``mid_of`` maps an edge (a, b) (both directions) to the vertex serving as its midpoint;
    edges not in it get a new midpoint, recorded in it. Returns (new_points, quads) or None
    when the polygon is not valid or a quad is not strictly convex (relative ``tol``).
    ``untangle``: the new vertices (all inside the polygon) may move to make every quad
    convex (``untangle_points``) when the centroid split does not.
    """
    tris = _cdt(points, loops)
    if tris is None:
        return None
    new_pts: list[np.ndarray] = []
    base = len(points)
    quads = []
    for a, b, c in tris:
        new_pts.append(points[[a, b, c]].mean(axis=0))
        g = base + len(new_pts) - 1
        for i, j in ((a, b), (b, c), (c, a)):
            if (i, j) not in mid_of:
                new_pts.append(0.5 * (points[i] + points[j]))
                mid_of[(i, j)] = mid_of[(j, i)] = base + len(new_pts) - 1
        quads.append((a, mid_of[(a, b)], g, mid_of[(c, a)]))
        quads.append((b, mid_of[(b, c)], g, mid_of[(a, b)]))
        quads.append((c, mid_of[(c, a)], g, mid_of[(b, c)]))
    newp = np.array(new_pts).reshape(-1, 2)
    q = np.array(quads, np.int64)
    allp = np.vstack([points, newp])
    if not _convex_ok(allp, q, tol=tol):
        if not untangle:
            return None
        allp = untangle_points(allp, q, np.arange(base, len(allp)))
        if not _convex_ok(allp, q, tol=tol):
            return None
        newp = allp[base:]
    return newp, q


def _coarse_midpoints(loops: list[np.ndarray]) -> tuple[list[np.ndarray], dict]:
    """Every other vertex of each loop, and the skipped ones as midpoints of the coarse edges."""
    coarse = [lp[0::2] for lp in loops]
    mid_of = {}
    for lp, cl in zip(loops, coarse):
        for i in range(len(cl)):
            a, b = int(cl[i]), int(cl[(i + 1) % len(cl)])
            mid_of[(a, b)] = mid_of[(b, a)] = int(lp[2 * i + 1])
    return coarse, mid_of


def triangle_split(points: np.ndarray, loop: np.ndarray):
    """Quads filling an even loop by the coarse-triangle split, or None when not valid.

    Every other loop vertex makes the coarse polygon (both choices are tried); the skipped
    vertices serve as the midpoints of its edges. Returns (new_points (k, 2), quads (m, 4))
    where quads index the concatenation of ``points`` and ``new_points``.
    """
    n = len(loop)
    if n % 2 or n < 6:
        return None
    for parity in (0, 1):
        coarse, mid_of = _coarse_midpoints([np.roll(loop, -parity)])
        res = _split_triangles(points, coarse, mid_of, tol=1e-4)
        if res is not None:
            return res
    return None


def pillow(points: np.ndarray, loop: np.ndarray, tries: int = 4000, seed: int = 0):
    """Fill a loop of four or six edges with an inner copy joined by a ring of quads.

    Four edges: the inner copy is one quad (five in all); six edges: the inner
    hexagon is split into three quads around a centre (nine in all). This
    closes darts and other shapes no single quad or hexagon split can fill.
    The inner vertices are searched among random convex combinations of the
    loop vertices (seeded, vectorised); the placement with the best worst
    scaled Jacobian among the valid ones wins. Returns (new_points, quads) or None.
    """
    n = len(loop)
    if n not in (4, 6):
        return None
    p = points[loop]
    base = len(points)
    ids = np.arange(base, base + n)
    ring = [[loop[k], loop[(k + 1) % n], ids[(k + 1) % n], ids[k]] for k in range(n)]
    local = [[k, (k + 1) % n, n + (k + 1) % n, n + k] for k in range(n)]
    if n == 4:
        inner_q = [list(ids)]
        local += [[4, 5, 6, 7]]
        extra = 0
    else:
        c = base + n
        inner_q = [[ids[0], ids[1], ids[2], c], [ids[2], ids[3], ids[4], c],
                   [ids[4], ids[5], ids[0], c]]
        local += [[6, 7, 8, 12], [8, 9, 10, 12], [10, 11, 6, 12]]
        extra = 1
    quads = np.array(ring + inner_q, np.int64)
    inner = _pillow_weights(n, tries, seed) @ p
    if extra:
        centre = inner.mean(axis=1, keepdims=True)
        inner = np.concatenate([inner, centre], axis=1)
    worst = _pillow_worst(np.ascontiguousarray(p), inner, np.array(local, np.int64))
    best = int(np.argmax(worst))
    if worst[best] <= 1e-4:
        return None
    return inner[best].copy(), quads


@njit(cache=True)
def _pillow_worst(p, inner, local):
    """Per try t, the worst corner sine of the quads ``local`` (ids < n: loop vertices ``p``,
    else inner vertex id - n of ``inner[t]``): ``corner_sines`` of the gathered quads, min."""
    n = p.shape[0]
    out = np.empty(inner.shape[0])
    xy = np.empty((4, 2))
    for t in range(inner.shape[0]):
        worst = np.inf
        for qi in range(local.shape[0]):
            for j in range(4):
                v = local[qi, j]
                src = p[v] if v < n else inner[t, v - n]
                xy[j, 0] = src[0]
                xy[j, 1] = src[1]
            worst = min(worst, _ring_worst(xy))
        out[t] = worst
    return out


_PILLOW_WEIGHTS: dict = {}


def _pillow_weights(n: int, tries: int, seed: int) -> np.ndarray:
    """``pillow``'s random convex weights (tries, n, n) of a loop of n vertices: each inner
    vertex a Dirichlet mix of the loop's, its own vertex weighted by 0.2-0.9. They depend on
    (n, tries, seed) only, so they are drawn once (read-only)."""
    k = (n, tries, seed)
    if k not in _PILLOW_WEIGHTS:
        rng = np.random.default_rng(seed)
        w = rng.dirichlet(np.ones(n), size=(tries, n))
        own = rng.uniform(0.2, 0.9, size=(tries, n, 1))
        w = (1 - own) * w + own * np.eye(n)[None]
        w.flags.writeable = False
        _PILLOW_WEIGHTS[k] = w
    return _PILLOW_WEIGHTS[k]


def region_split(points: np.ndarray, loops: list[np.ndarray]):
    """Guaranteed-for-polygons mesh of a whole region: coarse triangles split into three quads.

    The coarse polygon takes every other seed of every loop, starting at the
    loop's first seed (a corner: seeding gives every corner-to-corner chain an
    even number of edges), so corners stay and the skipped seeds serve as the
    midpoints of the coarse boundary edges. Returns (new_points, quads) or None.
    """
    coarse, mid_of = _coarse_midpoints(loops)
    return _split_triangles(points, coarse, mid_of, tol=1e-8)


def region_split_fine(points: np.ndarray, loops: list[np.ndarray]):
    """Like ``region_split`` but on all seeds: every boundary edge gets its midpoint.

    Used when the every-other-seed polygon is not simple (input vertices that
    turn by less than the corner angle lie between corners). The region's
    boundary edges are halved, so it is used only for regions without shared
    curves. Returns (new_points, quads, {(a, b): midpoint id}) or None.
    """
    mid_of: dict[tuple[int, int], int] = {}
    res = _split_triangles(points, loops, mid_of, tol=1e-8)
    if res is None:
        return None
    edges = [(int(a), int(b)) for lp in loops for a, b in zip(lp, np.roll(lp, -1))]
    split = {e: mid_of[e] for e in edges}
    return res[0], res[1], split


LOCAL_RINGS = (0, 1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48)


def parity_split(points: np.ndarray, loops: list[np.ndarray], tol: float = 1e-8):
    """Quads filling the polygon with holes ``loops`` (even edge total), its edges kept whole.

    The constrained Delaunay triangles of all the loop vertices are cut by midpoints on
    some interior edges, chosen (on a spanning tree of the triangles' adjacency, leaves
    first) so every triangle gets one or three: a triangle with three becomes three quads
    around its centroid, one with one is a quad (its midpoint is the fourth corner). Two
    one-midpoint triangles on the same midpoint are one quad without it. A cell of four
    fixed vertices that is not convex gets a pillow. The new vertices are then moved by
    ``untangle_points``. Returns (new_points, quads) or None (invalid polygon, a quad not
    strictly convex to the relative ``tol``).
    """
    n = len(points)
    if sum(len(lp) for lp in loops) % 2:
        return None
    tris = _cdt(points, loops, distinct=True)
    if tris is None:
        return None
    split = _parity_midpoints(tris, loops)
    if split is None:
        return None
    cells, new_pts, dead_mid = _cells(points, tris, split)
    quads = _cell_quads(points, cells, new_pts, tol)
    allp = np.vstack([points, np.array(new_pts).reshape(-1, 2)])
    q = np.array(quads, np.int64)
    if dead_mid:
        # drop the merged-away midpoints (renumber the new vertices)
        keep = np.ones(len(allp), bool)
        keep[list(dead_mid)] = False
        newid = np.cumsum(keep) - 1
        q = newid[q]
        allp = allp[keep]
    if not _convex_ok(allp, q, tol=tol):
        allp = untangle_points(allp, q, np.arange(n, len(allp)))
        if not _convex_ok(allp, q, tol=tol):
            return None
    return allp[n:], q


def _parity_midpoints(tris, loops):
    """Which interior edges of the triangles get a midpoint (edge -> bool) so that every
    triangle has one or three; None when no such choice exists."""
    bnd = set()
    for lp in loops:
        for a, b in zip(lp, np.roll(lp, -1)):
            bnd.add((min(int(a), int(b)), max(int(a), int(b))))
    edge_tris: dict[tuple[int, int], list[int]] = {}
    for ti, (a, b, c) in enumerate(tris):
        for i, j in ((a, b), (b, c), (c, a)):
            edge_tris.setdefault((min(i, j), max(i, j)), []).append(ti)
    inner = [e for e, ts in edge_tris.items() if e not in bnd]
    if any(len(edge_tris[e]) != 2 for e in inner):
        return None
    split = {e: True for e in inner}
    parity = [0] * len(tris)
    for e in inner:
        for ti in edge_tris[e]:
            parity[ti] ^= 1
    # spanning tree (BFS), then fix even triangles leaves first by toggling the parent edge
    adj: dict[int, list[tuple[int, tuple[int, int]]]] = {}
    for e in inner:
        t0, t1 = edge_tris[e]
        adj.setdefault(t0, []).append((t1, e))
        adj.setdefault(t1, []).append((t0, e))
    seen = [False] * len(tris)
    parent: list[tuple[int, tuple[int, int]] | None] = [None] * len(tris)
    order = []
    for root in range(len(tris)):
        if seen[root]:
            continue
        seen[root] = True
        queue = [root]
        while queue:
            t = queue.pop(0)
            order.append(t)
            for u, e in adj.get(t, []):
                if not seen[u]:
                    seen[u] = True
                    parent[u] = (t, e)
                    queue.append(u)
    for t in reversed(order):
        if parity[t] == 1:
            continue
        if parent[t] is None:
            return None
        u, e = parent[t]
        split[e] = not split[e]
        parity[t] ^= 1
        parity[u] ^= 1
    return split


def _cells(points, tris, split):
    """The triangles with their midpoints as cells (vertex lists; a merged pair of
    one-midpoint triangles is one cell, the other emptied), the new points, and the
    midpoints merged away."""
    n = len(points)
    # cells: polygons of the triangles with their midpoints; merge one-midpoint pairs
    new_pts: list[np.ndarray] = []
    mid: dict[tuple[int, int], int] = {}
    for e, sp in split.items():
        if sp:
            new_pts.append(0.5 * (points[e[0]] + points[e[1]]))
            mid[e] = n + len(new_pts) - 1

    def cell(ids):
        out = []
        for i, j in zip(ids, ids[1:] + ids[:1]):
            out.append(i)
            e = (min(i, j), max(i, j))
            if e in mid:
                out.append(mid[e])
        return out
    cells = [cell(t) for t in tris]
    single = {}
    for ti, c in enumerate(cells):
        if len(c) == 4:
            m = next(v for v in c if v >= n)
            single.setdefault(m, []).append(ti)
    dead_mid = set()
    for m, ts in single.items():
        if len(ts) == 2:
            t0, t1 = ts
            c0, c1 = cells[t0], cells[t1]
            k0 = c0.index(m)
            k1 = c1.index(m)
            # c0 = (.., p, m, q, ..) and c1 runs q, m, p: the union without m
            r0 = c0[k0 + 1:] + c0[:k0]
            r1 = c1[k1 + 1:] + c1[:k1]
            cells[t0] = r0[:-1] + r1[:-1]
            cells[t1] = []
            dead_mid.add(m)
    return cells, new_pts, dead_mid


def _cell_quads(points, cells, new_pts, tol):
    """Quads of the cells: a four-vertex cell is one (or a pillow when its fixed corners
    are not convex), a six-vertex one three around its centroid; ``new_pts`` grows."""
    n = len(points)
    quads = []
    for c in cells:
        if not c:
            continue
        if len(c) == 4:
            if all(v < n for v in c) and min_sj(points, np.array([c])) <= tol:
                # a non-convex cell of fixed vertices: a pillow (inner quad and a ring)
                cp = points[c]
                pl = pillow(points, np.array(c, np.int64))
                ip = pl[0] if pl is not None else 0.6 * cp + 0.4 * cp.mean(axis=0)
                base = n + len(new_pts)
                new_pts.extend(list(ip))
                r = list(range(base, base + 4))
                quads.extend([[c[k], c[(k + 1) % 4], r[(k + 1) % 4], r[k]] for k in range(4)])
                quads.append(r)
                continue
            quads.append(c)
        else:
            g = np.mean([points[v] if v < n else new_pts[v - n] for v in c], axis=0)
            new_pts.append(g)
            gi = n + len(new_pts) - 1
            for k in (0, 2, 4):
                quads.append([c[k], c[k + 1], gi, c[k - 1]])
    return quads


def local_split(points: np.ndarray, quads: np.ndarray, loop: np.ndarray, others=(),
                rings=LOCAL_RINGS):
    """Last resort local to a loop: its hole with k rings of quads, by ``parity_split``.

    The hole (the loop and the quads within ``k`` vertex rings of it, k growing from 0) is
    filled by the parity split of its constrained Delaunay triangles. The smallest hole
    whose quads all pass the guard's validity floor (scaled Jacobian 1e-3) wins, else the
    smallest with strictly convex quads at all. ``others`` are (id, loop) of the loops still
    open: one that borders the hole joins it. Returns (new points, quads, mask of the old
    quads kept, ids of the others meshed) or None.
    """
    last = -1
    fallback_res = None
    for k in rings:
        sel = quads_within(quads, loop, k) if k else np.zeros(0, np.int64)
        if len(sel) == last:
            break
        last = len(sel)
        qedge = set()
        for q in quads[sel]:
            for j in range(4):
                qedge.add((int(q[(j + 1) % 4]), int(q[j])))
        used = [j for j, lp in others
                if any((int(a), int(b)) in qedge for a, b in zip(lp, np.roll(lp, -1)))]
        extra = [lp for j, lp in others if j in set(used)]
        edges = hole_boundary(quads[sel], loop, extra)
        loops = chain_loops(edges, points)
        if not loops or any(len(lp) % 2 or len(lp) < 4 for lp in loops):
            continue
        res = parity_split(points, loops)
        if res is None:
            continue
        keep = np.ones(len(quads), bool)
        keep[sel] = False
        out = (res[0], res[1], keep, used)
        if min_sj(np.vstack([points, res[0]]), res[1]) >= min(1e-3, 0.25 * _sharpest(points, loops)):
            return out
        if fallback_res is None:
            fallback_res = out
    return fallback_res


def _sharpest(points: np.ndarray, loops: list[np.ndarray]) -> float:
    """The smallest sine of a convex interior angle of the loops (1 when none is convex)."""
    best = 1.0
    for lp in loops:
        sn = corner_sines(points[lp])
        sn = sn[sn > 0]
        if len(sn):
            best = min(best, float(sn.min()))
    return best


@njit(cache=True)
def _star_worst(P, qs, v, cand):
    """Per candidate place c of vertex v, the worst corner sine of the quads ``qs`` with v
    at c (``corner_sines`` of the moved quads, min)."""
    out = np.empty(cand.shape[0])
    xy = np.empty((4, 2))
    for t in range(cand.shape[0]):
        worst = np.inf
        for qi in range(qs.shape[0]):
            for j in range(4):
                u = qs[qi, j]
                if u == v:
                    xy[j, 0] = cand[t, 0]
                    xy[j, 1] = cand[t, 1]
                else:
                    xy[j, 0] = P[u, 0]
                    xy[j, 1] = P[u, 1]
            worst = min(worst, _ring_worst(xy))
        out[t] = worst
    return out


_UNTANGLE_SCALES = np.array([0.3, 0.1, 0.03, 0.01, 1e-3, 1e-4])


def untangle_points(points: np.ndarray, quads: np.ndarray, movable: np.ndarray,
                    sweeps: int = 40, samples: int = 48, seed: int = 0) -> np.ndarray:
    """Move the ``movable`` vertices to raise the worst scaled Jacobian of their quads.

    Gauss-Seidel max-min: each vertex in turn goes to the best of a few candidate places
    (the mean of its edge neighbours, the mean of its quads' other corners, random points
    around it at distances from 0.3 down to 1e-4 local edge lengths, and in the box of its
    neighbours) when
    that raises the worst scaled Jacobian of its quads; sweeps stop when nothing moves. After
    the first sweep a vertex is visited again only when a vertex of one of its quads moved.
    Returns the new points (a copy); other vertices keep their coordinates exactly.
    """
    P = np.array(points, dtype=np.float64, copy=True)
    rng = np.random.default_rng(seed)
    star: dict[int, list[int]] = {}
    for qi, q in enumerate(quads):
        for v in q:
            star.setdefault(int(v), []).append(qi)
    order = [int(v) for v in movable if int(v) in star]
    # worklist: after the first sweep only vertices sharing a quad with one that moved are
    # visited again (the others' quads did not change), so converged parts cost nothing
    active = set(order)
    for _ in range(sweeps):
        moved = False
        touched: set[int] = set()
        for v in order:
            if v not in active:
                continue
            qs = quads[star[v]]
            nb = set()
            for q in qs:
                k = int(np.nonzero(q == v)[0][0])
                nb.add(int(q[(k + 1) % 4]))
                nb.add(int(q[(k + 3) % 4]))
            nbp = P[sorted(nb)]
            others = P[np.unique(qs[qs != v])]
            h = float(np.sqrt(((nbp - P[v]) ** 2).sum(axis=1)).mean())
            lo, hi = nbp.min(axis=0), nbp.max(axis=0)
            scale = h * np.repeat(_UNTANGLE_SCALES, samples // (2 * len(_UNTANGLE_SCALES)) + 1)
            jig = rng.normal(0.0, 1.0, size=(len(scale), 2)) * scale[:, None]
            cand = np.vstack([P[v], nbp.mean(axis=0), others.mean(axis=0), P[v] + jig,
                              lo + (hi - lo) * rng.random((samples // 2, 2))])
            w = _star_worst(P, qs, v, cand)
            b = int(np.argmax(w))
            if w[b] > w[0] + 1e-9:
                P[v] = cand[b]
                moved = True
                touched.update(int(u) for u in qs.ravel())
        if not moved:
            break
        active = touched
    return P
