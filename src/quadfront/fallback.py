"""Last resorts for a front loop the engine could not close.

0. *Small loops first* (``_close_small``): a four-edge loop is closed by its own quad with
   its free vertices and their neighbours untangled (``untangle_close``; a loop vertex that
   would be left a doublet is dropped first), else merged with a neighbouring quad into a
   hexagon and split (``merge_hexagon``); a six-edge loop is split (``hexagon``).
1. *Re-advance*: remove the quads around the loop (one, two, three rings),
   and run the advancing front again on the larger hole, from a fresh start.
2. *Triangle split*: every other loop vertex makes a coarse polygon; its
   constrained Delaunay triangles are each split into three quads around the
   centroid, the skipped loop vertices serving as the midpoints of the coarse
   boundary edges. Every quad is checked; the split is used only when all are
   strictly convex.
3. *Local split* (``local_split``, counted as ``local_split``): when a loop resists both,
   its hole, grown by rings of quads only as far as needed, is filled by the parity split
   of its constrained Delaunay triangles (``parity_split``: interior Steiner points only,
   the hole's edges stay whole, new vertices untangled). The region-wide split in
   meshing.py is left for a region where even that fails.
All are counted in the report. Step 0 is common where many fronts meet (the paper's lake
under ``rules``: 74 of its 103 closures by its own quad); the others are rare.

After smoothing, ``improve_worst`` re-splits the worst quads with a neighbour (two, three
or, for a flat vertex closed off by one quad, the four-quad ladder) or re-advances the
patch of one to three vertex rings around them.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .geometry import polygon_area, wraps_once


def chain_loops(edges: list[tuple[int, int]], points: np.ndarray) -> list[np.ndarray] | None:
    """Chain directed boundary edges (interior on the left) into loops; None if ambiguous."""
    out: dict[int, list[int]] = {}
    for a, b in edges:
        out.setdefault(a, []).append(b)
    loops = []
    used = set()
    for a0, b0 in edges:
        if (a0, b0) in used:
            continue
        loop = [a0]
        u, v = a0, b0
        used.add((u, v))
        while v != a0 or len(loop) == 0:
            loop.append(v)
            cands = [w for w in out.get(v, []) if (v, w) not in used]
            if not cands:
                return None
            if len(cands) > 1:
                din = points[u] - points[v]

                def turn(w):
                    d = points[w] - points[v]
                    a = math.atan2(d[0] * din[1] - d[1] * din[0], d[0] * din[0] + d[1] * din[1])
                    return a if a > 0 else a + 2 * math.pi
                cands.sort(key=turn)
            w = cands[0]
            used.add((v, w))
            u, v = v, w
            if len(loop) > len(edges) + 1:
                return None
        if loop[-1] == a0:
            loop.pop()
        loops.append(np.array(loop, np.int64))
    return loops


def _convex_ok(points: np.ndarray, quads: np.ndarray, tol: float = 1e-4) -> bool:
    p = points[quads]
    e1 = np.roll(p, -1, axis=1) - p
    e0 = p - np.roll(p, 1, axis=1)
    cr = e0[..., 0] * e1[..., 1] - e0[..., 1] * e1[..., 0]
    ln = np.linalg.norm(e0, axis=2) * np.linalg.norm(e1, axis=2)
    return bool(np.all(cr > tol * ln))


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
    tris = []
    for t in shapely.get_parts(shapely.constrained_delaunay_triangles(poly)):
        xy = np.asarray(t.exterior.coords)[:3]
        try:
            ids = [key[tuple(p)] for p in xy]
        except KeyError:
            return None
        tris.append(ids[::-1] if polygon_area(xy) < 0 else ids)
    return tris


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
            cq = np.broadcast_to(P[qs], (len(cand),) + qs.shape + (2,)).copy()
            mask = qs == v
            cq[:, mask] = cand[:, None, :]
            e1 = np.roll(cq, -1, axis=2) - cq
            e0 = cq - np.roll(cq, 1, axis=2)
            cr = e0[..., 0] * e1[..., 1] - e0[..., 1] * e1[..., 0]
            ln = np.linalg.norm(e0, axis=3) * np.linalg.norm(e1, axis=3)
            w = (cr / np.maximum(ln, 1e-300)).min(axis=(1, 2))
            b = int(np.argmax(w))
            if w[b] > w[0] + 1e-9:
                P[v] = cand[b]
                moved = True
                touched.update(int(u) for u in qs.ravel())
        if not moved:
            break
        active = touched
    return P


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
    rng = np.random.default_rng(seed)
    w = rng.dirichlet(np.ones(n), size=(tries, n))
    own = rng.uniform(0.2, 0.9, size=(tries, n, 1))
    w = (1 - own) * w + own * np.eye(n)[None]
    inner = w @ p
    if extra:
        centre = inner.mean(axis=1, keepdims=True)
        inner = np.concatenate([inner, centre], axis=1)
    allp = np.concatenate([np.broadcast_to(p, (tries, n, 2)), inner], axis=1)
    cq = allp[:, np.array(local)]
    e1 = np.roll(cq, -1, axis=2) - cq
    e0 = cq - np.roll(cq, 1, axis=2)
    cr = e0[..., 0] * e1[..., 1] - e0[..., 1] * e1[..., 0]
    sj = cr / (np.linalg.norm(e0, axis=3) * np.linalg.norm(e1, axis=3) + 1e-300)
    worst = sj.min(axis=(1, 2))
    best = int(np.argmax(worst))
    if worst[best] <= 1e-4:
        return None
    return inner[best].copy(), quads


def _turn(p, k):
    a = p[k] - p[k - 1]
    b = p[(k + 1) % len(p)] - p[k]
    return a[0] * b[1] - a[1] * b[0]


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


def region_split(points: np.ndarray, loops: list[np.ndarray]):
    """Guaranteed-for-polygons mesh of a whole region: coarse triangles split into three quads.

    The coarse polygon takes every other seed of every loop, starting at the
    loop's first seed (a corner: seeding gives every corner-to-corner chain an
    even number of edges), so corners stay and the skipped seeds serve as the
    midpoints of the coarse boundary edges. Returns (new_points, quads) or None.
    """
    coarse, mid_of = _coarse_midpoints(loops)
    return _split_triangles(points, coarse, mid_of, tol=1e-8)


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
    quads = []
    for c in cells:
        if not c:
            continue
        if len(c) == 4:
            if all(v < n for v in c) and _min_sj(points, np.array([c])) <= tol:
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
        sel = _quads_around(quads, loop, k) if k else np.zeros(0, np.int64)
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
        edges = _hole_boundary(quads[sel], loop, extra)
        loops = chain_loops(edges, points)
        if not loops or any(len(lp) % 2 or len(lp) < 4 for lp in loops):
            continue
        res = parity_split(points, loops)
        if res is None:
            continue
        keep = np.ones(len(quads), bool)
        keep[sel] = False
        out = (res[0], res[1], keep, used)
        if _min_sj(np.vstack([points, res[0]]), res[1]) >= min(1e-3, 0.25 * _sharpest(points, loops)):
            return out
        if fallback_res is None:
            fallback_res = out
    return fallback_res


def _sharpest(points: np.ndarray, loops: list[np.ndarray]) -> float:
    """The smallest sine of a convex interior angle of the loops (1 when none is convex)."""
    best = 1.0
    for lp in loops:
        p = points[lp]
        a = np.roll(p, 1, axis=0) - p
        b = np.roll(p, -1, axis=0) - p
        cr = b[:, 0] * a[:, 1] - b[:, 1] * a[:, 0]
        ln = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
        sn = cr / np.maximum(ln, 1e-300)
        sn = sn[sn > 0]
        if len(sn):
            best = min(best, float(sn.min()))
    return best


def close_remaining(points, quads, remaining, boundary, max_size, advance_fn, counts, depth=0,
                    cheap=False):
    """Close every remaining loop; returns (points, quads). Raises MeshingError if impossible.

    ``cheap``: only the closures of a loop by itself that leave good quads (``_close_small``
    with ``good_only``: hexagon split, own quad, hexagon merge); a loop they cannot close
    raises. A re-meshed candidate patch is closed so: its quality is judged anyway, and the
    re-advances and splits below cost orders of magnitude more on sliver-rich meshes.
    """
    from .errors import MeshingError

    consumed: set[int] = set()
    for li, loop in enumerate(remaining):
        if li in consumed:
            continue
        done = False
        small = _close_small(points, quads, boundary, loop, counts, good_only=depth == 0 or cheap)
        if small is not None:
            points, quads, boundary = small
            continue
        if cheap:
            raise MeshingError(f"no cheap closure of a front loop of {len(loop)} edges")
        for rings in ((1, 2, 3) if depth < 2 else ()):
            sel = _quads_around(quads, loop, rings)
            edges = _hole_boundary(quads[sel], loop)
            loops = chain_loops(edges, points)
            if not loops or any(len(lp) % 2 for lp in loops):
                continue
            sizes = _loop_sizes(points, loops)
            keep = np.ones(len(quads), bool)
            keep[sel] = False
            res = advance_fn(points, loops, boundary, sizes, max_size)
            newp = res.points[len(points):]
            p2 = np.vstack([points, newp])
            b2 = np.concatenate([boundary, np.zeros(len(newp), boundary.dtype)])
            q2 = np.vstack([quads[keep], res.quads])
            ok = True
            if res.remaining:
                try:
                    p2, q2, b2 = close_remaining(p2, q2, res.remaining, b2, max_size, advance_fn,
                                                 counts, depth + 1)
                except MeshingError:
                    ok = False
            if ok:
                points, quads, boundary = p2, q2, b2
                counts["re_advance"] = counts.get("re_advance", 0) + 1
                done = True
                break
            split = triangle_split(points, loops[0]) if len(loops) == 1 else None
            if split is not None:
                newp, q = split
                points = np.vstack([points, newp])
                boundary = np.concatenate([boundary, np.zeros(len(newp), boundary.dtype)])
                quads = np.vstack([quads[keep], q])
                counts["triangle_split"] = counts.get("triangle_split", 0) + 1
                done = True
                break
        if not done and depth == 0:
            small = _close_small(points, quads, boundary, loop, counts)
            if small is not None:
                points, quads, boundary = small
                done = True
        if not done and depth == 0:
            others = [(j, remaining[j]) for j in range(li + 1, len(remaining))
                      if j not in consumed]
            local = local_split(points, quads, loop, others)
            if local is not None:
                newp, q, keep, used = local
                consumed.update(used)
                points = np.vstack([points, newp])
                boundary = np.concatenate([boundary, np.zeros(len(newp), boundary.dtype)])
                quads = np.vstack([quads[keep], q])
                counts["local_split"] = counts.get("local_split", 0) + 1
                done = True
        if not done:
            xy = points[loop].mean(axis=0)
            raise MeshingError(f"could not close a front loop of {len(loop)} edges near "
                               f"({xy[0]:.4g}, {xy[1]:.4g})")
    return points, quads, boundary


def _min_sj(points: np.ndarray, quads: np.ndarray) -> float:
    """Worst corner sine (scaled Jacobian) of ``quads`` (k, 4) over ``points``; a corner
    with a zero-length edge counts as 0."""
    return float(_min_sj_kernel(points, np.asarray(quads, np.int64).reshape(-1, 4)))


@njit(cache=True)
def _min_sj_kernel(points, quads):
    worst = np.inf
    for i in range(quads.shape[0]):
        for k in range(4):
            a, b, c = quads[i, (k + 3) % 4], quads[i, k], quads[i, (k + 1) % 4]
            e0x = points[b, 0] - points[a, 0]
            e0y = points[b, 1] - points[a, 1]
            e1x = points[c, 0] - points[b, 0]
            e1y = points[c, 1] - points[b, 1]
            ln = math.sqrt(e0x * e0x + e0y * e0y) * math.sqrt(e1x * e1x + e1y * e1y)
            w = (e0x * e1y - e0y * e1x) / max(ln, 1e-300)
            if w < worst:
                worst = w
    return worst


def hexagon_split(points: np.ndarray, h: np.ndarray, ladder: bool = False):
    """Best valid split of a six-edge loop: two quads by a long diagonal, three around a
    centre, or (when it beats those by ``LADDER_MARGIN``) the four-quad ladder.

    Returns (new_points, quads, worst scaled Jacobian) or None.
    """
    best = None
    h = np.asarray(h, np.int64)
    for i in range(3):
        r = h[_LADDER_ROT[i]]  # np.roll(h, -i)
        q = np.array([r[[0, 1, 2, 3]], r[[3, 4, 5, 0]]], np.int64)
        w = _min_sj(points, q)
        if w > 1e-3 and (best is None or w > best[2]):
            best = (np.zeros((0, 2)), q, w)
    base = len(points)
    c = points[h].mean(axis=0)
    allp = np.vstack([points, c])
    for i in range(2):
        r = h[_LADDER_ROT[i]]
        q = np.array([[r[0], r[1], r[2], base], [r[2], r[3], r[4], base],
                      [r[4], r[5], r[0], base]], np.int64)
        w = _min_sj(allp, q)
        if w > 1e-3 and (best is None or w > best[2]):
            best = (c[None], q, w)
    if ladder:
        lad = _ladder_split(points, h)
        if lad is not None and lad[2] > 1e-3 and (best is None or lad[2] > best[2] + LADDER_MARGIN):
            best = lad
    return best


LADDER_MARGIN = 0.1
LADDER_FLAT = math.radians(150.0)


def _max_angle(points: np.ndarray, q: np.ndarray) -> tuple[float, int]:
    """The largest corner angle of quad q (radians) and its corner index."""
    p = points[q]
    a = np.roll(p, 1, axis=0) - p
    b = np.roll(p, -1, axis=0) - p
    cr = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    ang = np.arctan2(cr, (a * b).sum(axis=1))
    k = int(np.argmax(ang))
    return float(ang[k]), k
_LADDER_ROT = np.array([np.roll(np.arange(6), -i) for i in range(6)])


def _ladder_eval(p: np.ndarray, c1: np.ndarray, c2: np.ndarray) -> np.ndarray:
    """Worst scaled Jacobian of the ladder quads for hexagon rotations ``p`` (r, 6, 2) and
    candidate new vertices c1, c2 (r, k, 2); returns (r, k)."""
    r, k = c1.shape[:2]
    hp = np.broadcast_to(p[:, None], (r, k, 6, 2))
    Q = np.empty((r, k, 4, 4, 2))
    Q[:, :, 0] = np.stack([hp[:, :, 0], hp[:, :, 1], c1, hp[:, :, 5]], axis=2)
    Q[:, :, 1] = np.stack([hp[:, :, 1], hp[:, :, 2], c2, c1], axis=2)
    Q[:, :, 2] = np.stack([hp[:, :, 2], hp[:, :, 3], hp[:, :, 4], c2], axis=2)
    Q[:, :, 3] = np.stack([c1, c2, hp[:, :, 4], hp[:, :, 5]], axis=2)
    e1 = np.roll(Q, -1, axis=3) - Q
    e0 = Q - np.roll(Q, 1, axis=3)
    cr = e0[..., 0] * e1[..., 1] - e0[..., 1] * e1[..., 0]
    ln = np.linalg.norm(e0, axis=4) * np.linalg.norm(e1, axis=4)
    return (cr / np.maximum(ln, 1e-300)).min(axis=(2, 3))


def _ladder_split(points: np.ndarray, h: np.ndarray, samples: int = 48, seed: int = 0):
    """Best split of a six-edge loop into four quads with two new vertices (a 'ladder').

    Quads (h0, h1, c1, h5), (h1, h2, c2, c1), (h2, h3, h4, c2), (c1, c2, h4, h5): h0 and h3
    get one quad, the other four two, so a flat vertex left in one quad (a boundary vertex
    closed off by a triangle-like quad) gets two. All six rotations are tried; c1 and c2
    are searched among random convex combinations of the hexagon's vertices weighted
    towards (h0, h1, h5) and (h2, h3, h4), then refined around the best. Returns
    (new_points (2, 2), quads, worst scaled Jacobian) or None.
    """
    p = points[h][_LADDER_ROT]                          # (6, 6, 2)
    rng = np.random.default_rng(seed)
    w1 = rng.dirichlet(np.ones(6), size=samples)
    w2 = rng.dirichlet(np.ones(6), size=samples)
    w1[:, [0, 1, 5]] += 0.5
    w2[:, [2, 3, 4]] += 0.5
    w1 /= w1.sum(axis=1, keepdims=True)
    w2 /= w2.sum(axis=1, keepdims=True)
    c1 = np.einsum("kj,rjd->rkd", w1, p)
    c2 = np.einsum("kj,rjd->rkd", w2, p)
    w = _ladder_eval(p, c1, c2)
    j = np.argmax(w, axis=1)
    r = np.arange(6)
    b1, b2 = c1[r, j], c2[r, j]
    size = np.linalg.norm(p - p.mean(axis=1, keepdims=True), axis=2).mean(axis=1)
    for scale in (0.1, 0.03):
        d = rng.normal(0.0, scale, size=(2, samples, 2))
        n1 = np.concatenate([b1[:, None], b1[:, None] + size[:, None, None] * d[0]], axis=1)
        n2 = np.concatenate([b2[:, None], b2[:, None] + size[:, None, None] * d[1]], axis=1)
        w = _ladder_eval(p, n1, n2)
        j = np.argmax(w, axis=1)
        b1, b2 = n1[r, j], n2[r, j]
    ww = w[r, j]
    i = int(np.argmax(ww))
    hr = h[_LADDER_ROT[i]]
    base = len(points)
    quads = np.array([[hr[0], hr[1], base, hr[5]], [hr[1], hr[2], base + 1, base],
                      [hr[2], hr[3], hr[4], base + 1], [base, base + 1, hr[4], hr[5]]], np.int64)
    return np.array([b1[i], b2[i]]), quads, float(ww[i])

def merge_close(points, quads, loop):
    """Close a four-edge loop with a neighbouring quad as a hexagon split.

    Returns (quad to drop, new points, quads, worst scaled Jacobian) or None.
    """
    m = len(loop)
    if m != 4:
        return None
    best = None
    loopl = [int(v) for v in loop]
    # quads containing a reversed loop edge, among the quads at a loop vertex (one pass over
    # the mesh: this runs for every small leftover loop of a large mesh)
    at = (quads == loopl[0]) | (quads == loopl[1]) | (quads == loopl[2]) | (quads == loopl[3])
    near = np.flatnonzero(at.any(axis=1))
    sub = quads[near]
    nxt = np.roll(sub, -1, axis=1)
    for k in range(4):
        a, b = loopl[k], loopl[(k + 1) % 4]
        hit = near[((sub == b) & (nxt == a)).any(axis=1)]
        for qi in hit:
            hexa = _union_hexagon(loopl, k, [int(v) for v in quads[qi]])
            if hexa is None:
                continue
            res = hexagon_split(points, hexa)
            if res is not None and (best is None or res[2] > best[3]):
                best = (qi, res[0], res[1], res[2])
    return best


def _closed_star(quads: np.ndarray, v: int) -> bool:
    """True when the quads at v close one fan around it (each edge at v in two of them)."""
    out, inc = [], []
    for q in quads:
        k = np.flatnonzero(q == v)
        if len(k) != 1:
            return False
        k = int(k[0])
        out.append(int(q[(k + 1) % 4]))
        inc.append(int(q[(k + 3) % 4]))
    return len(out) >= 3 and sorted(out) == sorted(inc) and len(set(out)) == len(out)


def _drop_doublets(loop: list[int], quads: np.ndarray, boundary: np.ndarray):
    """Merge the loop with each quad that would leave a loop vertex with two quads only.

    A loop (v, b, c, d) whose free vertex v has one quad, (v, d, y, b), around it would make
    v a doublet (two quads, one corner beyond 180 degrees): v is dropped and the loop becomes
    (b, c, d, y) in place of that quad. Returns (loop, the quads left, the rows of the input
    ``quads`` they are), or (None, None, None) if degenerate.
    """
    rows = np.arange(len(quads))
    for _ in range(8):
        for i, v in enumerate(loop):
            if boundary[v]:
                continue
            at = np.flatnonzero((quads == v).any(axis=1))
            if len(at) != 1:
                continue
            qv = quads[at[0]]
            k = int(np.flatnonzero(qv == v)[0])
            b, c, d = loop[(i + 1) % 4], loop[(i + 2) % 4], loop[(i + 3) % 4]
            if int(qv[(k + 1) % 4]) != d or int(qv[(k + 3) % 4]) != b:
                continue
            y = int(qv[(k + 2) % 4])
            if y in loop:
                return None, None, None
            quads = np.delete(quads, at[0], axis=0)
            rows = np.delete(rows, at[0])
            loop = [b, c, d, y]
            break
        else:
            break
    return loop, quads, rows


def _window(quads: np.ndarray, verts, rings: int) -> np.ndarray:
    """Rows of the quads within ``rings`` vertex rings of ``verts`` (rings 1: the quads at
    them), ascending: every quad at a vertex within rings - 1 of them is among them."""
    verts = np.asarray(verts, np.int64)
    if not len(quads):
        return np.zeros(0, np.int64)
    mark = np.zeros(max(int(quads.max()), int(verts.max())) + 1, np.bool_)
    mark[verts] = True
    return _window_kernel(np.ascontiguousarray(quads, np.int64), mark, rings)


@njit(cache=True)
def _window_kernel(quads, mark, rings):
    at = np.zeros(len(quads), np.bool_)
    for r in range(rings):
        for i in range(len(quads)):
            if not at[i] and (mark[quads[i, 0]] or mark[quads[i, 1]] or mark[quads[i, 2]]
                              or mark[quads[i, 3]]):
                at[i] = True
        if r + 1 < rings:
            for i in range(len(quads)):
                if at[i]:
                    for k in range(4):
                        mark[quads[i, k]] = True
    return np.flatnonzero(at)


def untangle_close(points, quads, boundary, loop):
    """Close a four-edge loop by its own quad, its free vertices and their neighbours moved.

    A loop the engine left is a dart or a bow tie (a corner beyond 180 degrees). A loop
    vertex that would be left with two quads is dropped first (``_drop_doublets``); then the
    quad of its four vertices is added and the interior vertices of the loop and of its quads'
    neighbours whose quads then close a fan around them are moved by the max-min search of
    ``smoothing.optimize_worst`` (on the patch alone). Vertices on the boundary or on another
    open loop stay put. Returns (points, quads, worst scaled Jacobian of the quads at the
    moved vertices) or None; no vertex is added, so the loop costs at most one quad instead
    of a re-meshed patch.
    """
    if len(loop) != 4 or len(set(int(v) for v in loop)) != 4:
        return None
    loop0 = [int(v) for v in loop]
    # the work is local: on the quads within k + 2 vertex rings of the loop, which hold every
    # quad the steps below look at when at most k doublets are dropped (the window grows
    # until it does); the result is the same as on the whole mesh, at O(patch) per step
    rings = 3
    while True:
        win = _window(quads, loop0, rings)
        loop, sub_q, kept = _drop_doublets(loop0, quads[win], boundary)
        if loop is None or len(win) - len(kept) <= rings - 2 or len(win) == len(quads):
            break
        rings = len(win) - len(kept) + 3
    if loop is None:
        return None
    q = np.vstack([sub_q, np.asarray(loop, np.int64)[None]])
    at_loop = np.flatnonzero(np.isin(q, loop).any(axis=1))
    ring = np.unique(q[at_loop])
    near = q[np.isin(q, ring).any(axis=1)]
    movable = []
    for v in ring:
        v = int(v)
        if not boundary[v] and _closed_star(near[(near == v).any(axis=1)], v):
            movable.append(v)
    sel = np.isin(q, movable).any(axis=1)
    sel[-1] = True      # the loop's quad is judged even when none of its vertices moves
    sub = q[sel]
    moved = points
    if movable:
        from .smoothing import optimize_worst

        # on the patch alone (local ids): the kernel's work is the patch's, not the mesh's
        ids, local = np.unique(sub, return_inverse=True)
        fixed = ~np.isin(ids, movable)
        p_local, _ = optimize_worst(points[ids], local.reshape(sub.shape), fixed,
                                    threshold=0.5, rings=1, sweeps=UNTANGLE_SWEEPS)
        moved = points.copy()
        moved[ids] = p_local
    w = _min_sj(moved, sub)
    if w <= 0.0 or not all(wraps_once(moved, sub[(sub == v).any(axis=1)], v) for v in movable):
        return None
    keep = np.ones(len(quads), bool)
    keep[win] = False
    keep[win[kept]] = True
    out_q = np.vstack([quads[keep], q[-1:]])
    return moved, out_q, w


#: the worst scaled Jacobian an untangled loop must leave around it, at every depth (the
#: merge's floor at depth 0; the smoothing and the worst quads' re-meshes that follow raise
#: what is left)
UNTANGLE_FLOOR = 0.15
#: sweeps of the max-min moves that untangle a leftover loop
UNTANGLE_SWEEPS = 6


def _close_small(points, quads, boundary, loop, counts, good_only=False):
    """Close the loop by itself, or None: a six-edge loop by a hexagon split, a four-edge one
    by its own quad (``untangle_close``) or a hexagon merge with a neighbour; unless
    ``good_only``, then a triangle split (more than four edges) or a pillow."""
    floor = 0.15 if good_only else 1e-3
    if len(loop) == 6:
        hx = hexagon_split(points, loop)
        if hx is not None and hx[2] > floor:
            counts["hexagon"] = counts.get("hexagon", 0) + 1
            return (np.vstack([points, hx[0]]), np.vstack([quads, hx[1]]),
                    np.concatenate([boundary, np.zeros(len(hx[0]), boundary.dtype)]))
    if len(loop) == 4:
        uc = untangle_close(points, quads, boundary, loop)
        if uc is not None and uc[2] > UNTANGLE_FLOOR:
            counts["untangle_close"] = counts.get("untangle_close", 0) + 1
            return uc[0], uc[1], boundary
        mc = merge_close(points, quads, loop)
        if mc is not None and mc[3] > floor:
            qi, newp, q, _ = mc
            keep = np.ones(len(quads), bool)
            keep[qi] = False
            counts["merge_hexagon"] = counts.get("merge_hexagon", 0) + 1
            return (np.vstack([points, newp]), np.vstack([quads[keep], q]),
                    np.concatenate([boundary, np.zeros(len(newp), boundary.dtype)]))
    if good_only:
        return None
    small = triangle_split(points, loop) if len(loop) > 4 else None
    key = "triangle_split"
    if small is None:
        small = pillow(points, loop)
        key = "pillow"
    if small is None:
        return None
    newp, q = small
    counts[key] = counts.get(key, 0) + 1
    return (np.vstack([points, newp]), np.vstack([quads, q]),
            np.concatenate([boundary, np.zeros(len(newp), boundary.dtype)]))


def _quads_around(quads, loop, rings):
    verts = set(int(v) for v in loop)
    sel = np.zeros(len(quads), bool)
    for _ in range(rings):
        hit = np.isin(quads, list(verts)).any(axis=1)
        sel |= hit
        verts |= set(int(v) for v in quads[hit].ravel())
    return np.nonzero(sel)[0]


def _hole_boundary(qs, loop, extra=()):
    """Directed boundary (interior on the left) of the selected quads plus the loops' holes."""
    cnt: dict[tuple[int, int], int] = {}
    order = []
    for q in qs:
        for k in range(4):
            e = (int(q[k]), int(q[(k + 1) % 4]))
            order.append(e)
            cnt[e] = cnt.get(e, 0) + 1
    for lp in (loop, *extra):
        m = len(lp)
        for k in range(m):
            e = (int(lp[k]), int(lp[(k + 1) % m]))
            order.append(e)
            cnt[e] = cnt.get(e, 0) + 1
    return [e for e in order if (e[1], e[0]) not in cnt]


def _loop_sizes(points, loops):
    sizes = np.zeros(len(points))
    for lp in loops:
        p = points[lp]
        e = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)
        sizes[lp] = 0.5 * (e + np.roll(e, 1))
    return sizes


def improve_worst(points: np.ndarray, quads: np.ndarray, region: np.ndarray, fixed: np.ndarray,
                  advance_fn, *, threshold: float = 0.3, max_patches: int = 2000,
                  rings: int = 3, key: str = "sj"):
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
    Returns (points, quads, region, number of patches replaced).

    ``key="rs"`` does the same for the quads whose squareness R^s (paper eq. 11) is below
    ``threshold``: ring patches only, each candidate's leftover loops closed and the candidate
    smoothed and optimised inside its hole before it is judged (``_repatch(relaxed=True)``), kept
    when its worst R^s beats the old patch's by 0.05 and its worst scaled Jacobian is at least
    min(the old patch's, 0.3); not for quads a fixed corner keeps
    below the threshold, and for at most ``RS_PATCHES`` + 1 per 1000 quads.
    """
    from .quality import per_quad_rs, per_quad_scaled_jacobian

    sj = per_quad_scaled_jacobian(points, quads)
    rs_key = key == "rs"
    score = per_quad_rs(points, quads) if rs_key else sj
    bad = np.argsort(score)
    bad = bad[score[bad] < threshold][:max_patches]
    if rs_key and len(bad):
        # not the quads a fixed corner keeps below the threshold (sharp input corners), and
        # a few per mesh: a paper-style polygon with sub-degree corners has thousands
        from .smoothing import _fixed_corner_bound

        bound = _fixed_corner_bound(points, quads[bad], ~fixed, rs=True)
        bad = bad[bound >= threshold][:RS_PATCHES + len(quads) // 1000]
    if not len(bad):
        return points, quads, region, 0
    n = len(points)
    # vertex -> quads
    order = np.argsort(quads.ravel(), kind="stable")
    vq = order // 4
    starts = np.searchsorted(quads.ravel()[order], np.arange(n + 1))
    alive = np.ones(len(quads), bool)
    touched = np.zeros(len(quads), bool)
    new_pts: list[np.ndarray] = []
    new_quads: list[np.ndarray] = []
    new_region: list[int] = []
    replaced = 0
    base = n
    # quads re-meshed in patches beyond the first ring, at most about the mesh's size (the
    # work stays linear on meshes with many bad quads: slivers of sharp inputs)
    budget = len(quads)
    relaxed_left = RS_PATCHES + len(quads) // 1000
    lazy: dict = {}

    def valence():
        if not lazy:
            lazy["val"], bmask = _valence_counts(quads, n)
            lazy["bnd"] = bmask | fixed
        return lazy["val"], lazy["bnd"]

    def acceptable(w, old, q_old, q_new):
        # a swap better by a margin; a ladder (two new vertices of valence 3) below the
        # threshold only when it adds no extraordinary point
        if w <= old + 0.05:
            return False
        return w >= threshold or len(q_new) < len(q_old) + 2 or \
            _ep_delta(q_old, q_new, *valence(), n) <= 0

    for qi in bad:
        if touched[qi]:
            continue
        best = None
        swap = None if rs_key else _swap(points, quads, region, alive, touched, vq, starts, qi)
        if swap is not None:
            gone = np.array([qi, swap[0]])
            if acceptable(swap[2], float(sj[qi]), quads[gone], swap[1]):
                best = (swap[3], swap[1], swap[2], gone)
        # patches of one, two, three vertex rings around the quad: a larger hole gives the
        # front room to move the quad's irregularity (a flat boundary vertex closed by one
        # quad, a sliver where two fronts met) inside, where it costs an interior EP only
        # a quad whose worst corner sits in a fixed corner too sharp to reach the threshold
        # cannot be fixed by a larger patch: one ring only
        k = _worst_corner(points, quads[qi])
        v = int(quads[qi][k])
        reach = rings if budget > 0 else 1
        if not rs_key and fixed[v] and \
                _corner_total(points, quads, vq[starts[v]:starts[v + 1]], v) \
                < math.asin(min(threshold, 1.0)):
            reach = 1
        # candidates judged as they will end up (leftover loops closed, smoothed and optimised
        # inside the hole: ``_repatch(relaxed=True)``) for the squareness key, and for the
        # worst few quads below SJ_RELAXED (a budget: a paper-style polygon has thousands of
        # slivers at its corners)
        relax_sj = not rs_key and float(sj[qi]) < SJ_RELAXED and reach > 1 and \
            relaxed_left > 0
        if relax_sj:
            relaxed_left -= 1
        verts = {int(v) for v in quads[qi]}
        patch = np.zeros(0, np.int64)
        for _ring in range(reach):
            if best is not None and best[2] >= threshold:
                break
            grown = np.unique(np.concatenate([vq[starts[v]:starts[v + 1]] for v in verts]))
            grown = grown[(region[grown] == region[qi]) & alive[grown] & ~touched[grown]]
            if qi not in grown or len(grown) == len(patch):
                break
            patch = grown
            if _ring:
                budget -= len(patch)
            verts = {int(v) for v in quads[patch].ravel()}
            cand = _repatch(points, quads, patch, fixed, advance_fn, n, rs_key or relax_sj)
            if cand is None:
                continue
            if rs_key:
                if cand[2] < min(float(sj[patch].min()), 0.3):
                    continue
                w = float(per_quad_rs(np.vstack([points, cand[0]]), cand[1]).min())
                cand = (cand[0], cand[1], w)
            old = float(score[patch].min())
            if (best is None or cand[2] > best[2]) and cand[2] > old + 0.05:
                best = (cand[0], cand[1], cand[2], patch)
        if best is None:
            continue
        newp, q, _, gone = best
        if lazy:
            _ep_delta(quads[gone], q, lazy["val"], lazy["bnd"], n, apply=True)
        # renumber the patch's new vertices into the global list
        q = q.copy()
        isnew = q >= n
        q[isnew] = q[isnew] - n + base
        base += len(newp)
        new_pts.append(newp)
        new_quads.append(q)
        new_region.extend([int(region[qi])] * len(q))
        alive[gone] = False
        touched[gone] = True
        replaced += 1
    if not replaced:
        return points, quads, region, 0
    points = np.vstack([points] + new_pts)
    quads = np.vstack([quads[alive]] + new_quads)
    region = np.concatenate([region[alive], np.array(new_region, region.dtype)])
    return points, quads, region, replaced


def _edges(quads: np.ndarray) -> set:
    out = set()
    for q in quads:
        for k in range(4):
            a, b = int(q[k]), int(q[(k + 1) % 4])
            out.add((min(a, b), max(a, b)))
    return out


def _valence_counts(quads: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Edges at each vertex of the mesh, and the mask of vertices on its boundary."""
    a = quads.ravel()
    b = np.roll(quads, -1, axis=1).ravel()
    key = np.minimum(a, b) * n + np.maximum(a, b)
    u, c = np.unique(key, return_counts=True)
    lo, hi = u // n, u % n
    val = np.bincount(np.concatenate([lo, hi]), minlength=n).astype(np.int64)
    mask = np.zeros(n, bool)
    mask[lo[c == 1]] = True
    mask[hi[c == 1]] = True
    return val, mask


def _ep_delta(q_old, q_new, val, on_bnd, n, apply=False) -> int:
    """Change in the number of interior vertices of valence != 4 when the quads ``q_old``
    are replaced by ``q_new`` (new vertices: ids >= n); ``apply`` updates ``val``."""
    eo, en = _edges(q_old), _edges(q_new)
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


def _worst_corner(points: np.ndarray, q: np.ndarray) -> int:
    """Index of the corner of quad q with the smallest scaled Jacobian."""
    p = points[q]
    e1 = np.roll(p, -1, axis=0) - p
    e0 = p - np.roll(p, 1, axis=0)
    cr = e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0]
    return int(np.argmin(cr / np.maximum(np.linalg.norm(e0, axis=1) *
                                         np.linalg.norm(e1, axis=1), 1e-300)))


def _corner_total(points: np.ndarray, quads: np.ndarray, around: np.ndarray, v: int) -> float:
    """Sum of the corner angles at vertex v of the quads ``around`` it (radians)."""
    tot = 0.0
    for q in quads[around]:
        k = int(np.nonzero(q == v)[0][0])
        a = points[q[(k + 3) % 4]] - points[v]
        b = points[q[(k + 1) % 4]] - points[v]
        tot += math.atan2(abs(a[0] * b[1] - a[1] * b[0]), float(a @ b))
    return tot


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


def _repatch(points, quads, patch, fixed, advance_fn, n, relaxed=False):
    """Best re-mesh of the hole the quads ``patch`` leave: hexagon split or fresh advance.

    ``relaxed``: the loops the fresh advance leaves are closed by their cheap closures
    (``close_remaining(cheap=True)``: hexagon split, own quad, hexagon merge; a candidate
    with a loop they cannot close is dropped), and the candidate is smoothed and max-min
    optimised inside the hole before it is judged. Returns (new points, quads, worst scaled
    Jacobian) or None.
    """
    if len(patch) > REPATCH_MAX_LOOP ** 2 // 16:
        return None   # as many quads as a compact hole of REPATCH_MAX_LOOP edges holds
    edges = _hole_boundary(quads[patch], np.zeros(0, np.int64))
    loops = chain_loops(edges, points)
    if loops is None or len(loops) != 1 or len(loops[0]) % 2 or len(loops[0]) > REPATCH_MAX_LOOP:
        return None
    loop = loops[0]
    if len(set(loop.tolist())) != len(loop):
        return None
    best = None
    if len(loop) == 6:
        hx = hexagon_split(points, loop)
        if hx is not None:
            best = (hx[0], hx[1], hx[2])
    sizes = _loop_sizes(points, [loop])
    try:
        res = advance_fn(points, [loop], fixed.astype(np.int64), sizes,
                         float(sizes[loop].max()))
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
        from .errors import MeshingError

        bnd = np.zeros(len(res.points), np.int64)
        bnd[:n] = 1
        try:
            done = close_remaining(res.points, res.quads, res.remaining, bnd,
                                   float(sizes[loop].max()), advance_fn, {}, cheap=True)[:2]
        except MeshingError:
            pass
    if done is not None and len(done[1]):
        newp = _relaxed(*done, n) if relaxed else done[0][n:]
        w = _min_sj(np.vstack([points, newp]), done[1])
        if best is None or w > best[2]:
            best = (newp, done[1], w)
    return best


def _relaxed(points, quads, n):
    """The new vertices (ids >= n) of a re-meshed hole, smoothed and max-min optimised
    inside it (the hole's own vertices stay): a candidate is judged as it will end up."""
    from .smoothing import optimize_worst, smooth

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


def _union_hexagon(p: list[int], k: int, n: list[int]) -> np.ndarray | None:
    """The six-edge boundary of two CCW four-cycles sharing an edge, or None.

    ``p[k] -> p[k + 1]`` is the shared edge in ``p``; ``n`` must run along it backwards.
    """
    a, b = p[k], p[(k + 1) % 4]
    j = n.index(b) if b in n else -1
    if j < 0 or n[(j + 1) % 4] != a:
        return None
    hexa = [b, p[(k + 2) % 4], p[(k + 3) % 4], a, n[(j + 2) % 4], n[(j + 3) % 4]]
    if len(set(hexa)) != 6:
        return None
    return np.array(hexa, np.int64)


def _swap(points, quads, region, alive, touched, vq, starts, qi):
    """Best re-split of quad qi and one edge neighbour as a hexagon (the quad 'diagonal swap').

    The four-quad ladder is tried only when qi has a flat corner (over ``LADDER_FLAT``) at a
    vertex of no other quad: a boundary vertex the quad closes off although the boundary is
    nearly straight there, which no two- or three-quad split can give a second quad. Returns (neighbour, quads, worst scaled
    Jacobian of the pair's replacement, new points) or None.
    """
    q = [int(v) for v in quads[qi]]
    k = _max_angle(points, quads[qi])
    v = q[k[1]]
    ladder = k[0] > LADDER_FLAT and starts[v + 1] - starts[v] == 1
    best = None
    for k in range(4):
        a, b = q[k], q[(k + 1) % 4]
        cand = np.intersect1d(vq[starts[a]:starts[a + 1]], vq[starts[b]:starts[b + 1]])
        for nb in cand:
            if nb == qi or not alive[nb] or touched[nb] or region[nb] != region[qi]:
                continue
            hexa = _union_hexagon(q, k, [int(v) for v in quads[nb]])
            if hexa is None:
                continue
            hx = hexagon_split(points, hexa, ladder=ladder)
            if hx is not None and (best is None or hx[2] > best[2]):
                best = (int(nb), hx[1], hx[2], hx[0])
    return best
