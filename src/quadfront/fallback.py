"""Last resorts for a front loop the engine could not close.

1. *Re-advance*: remove the quads around the loop (one, two, three rings),
   and run the advancing front again on the larger hole, from a fresh start.
2. *Triangle split*: every other loop vertex makes a coarse polygon; its
   constrained Delaunay triangles are each split into three quads around the
   centroid, the skipped loop vertices serving as the midpoints of the coarse
   boundary edges. Every quad is checked; the split is used only when all are
   strictly convex.
Both are counted in the report; neither is used on most meshes.
"""
from __future__ import annotations

import math

import numpy as np

from .geometry import polygon_area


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


def _split_triangles(points: np.ndarray, loops: list[np.ndarray], mid_of: dict, tol: float):
    """Quads of the polygon with holes ``loops``: its constrained Delaunay triangles, each
    split into three quads around its centroid (always convex for a proper triangle).

    ``mid_of`` maps an edge (a, b) (both directions) to the vertex serving as its midpoint;
    edges not in it get a new midpoint, recorded in it. Returns (new_points, quads) or None
    when the polygon is not valid or a quad is not strictly convex (relative ``tol``).
    """
    import shapely

    poly = shapely.Polygon(points[loops[0]], [points[lp] for lp in loops[1:]])
    if not poly.is_valid or poly.area <= 0:
        return None
    key = {tuple(points[v]): int(v) for lp in loops for v in lp}
    new_pts: list[np.ndarray] = []
    base = len(points)
    quads = []
    for t in shapely.get_parts(shapely.constrained_delaunay_triangles(poly)):
        xy = np.asarray(t.exterior.coords)[:3]
        try:
            ids = [key[tuple(p)] for p in xy]
        except KeyError:
            return None
        if polygon_area(xy) < 0:
            ids = ids[::-1]
        a, b, c = ids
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
    if not _convex_ok(np.vstack([points, newp]), q, tol=tol):
        return None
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


def close_remaining(points, quads, remaining, boundary, max_size, advance_fn, counts, depth=0):
    """Close every remaining loop; returns (points, quads). Raises MeshingError if impossible."""
    from .errors import MeshingError

    for loop in remaining:
        done = False
        small = _close_small(points, quads, boundary, loop, counts, good_only=depth == 0)
        if small is not None:
            points, quads, boundary = small
            continue
        for rings in ((1, 2, 3) if depth < 2 else ()):
            sel = _quads_around(quads, loop, rings)
            edges = _hole_boundary(quads[sel], loop)
            loops = chain_loops(edges, points)
            if loops is None or any(len(lp) % 2 for lp in loops):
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
        if not done:
            xy = points[loop].mean(axis=0)
            raise MeshingError(f"could not close a front loop of {len(loop)} edges near "
                               f"({xy[0]:.4g}, {xy[1]:.4g})")
    return points, quads, boundary


def _min_sj(points: np.ndarray, quads: np.ndarray) -> float:
    p = points[quads]
    e1 = np.roll(p, -1, axis=1) - p
    e0 = p - np.roll(p, 1, axis=1)
    cr = e0[..., 0] * e1[..., 1] - e0[..., 1] * e1[..., 0]
    ln = np.linalg.norm(e0, axis=2) * np.linalg.norm(e1, axis=2)
    return float(np.min(cr / np.maximum(ln, 1e-300)))


def hexagon_split(points: np.ndarray, h: np.ndarray):
    """Best valid split of a six-edge loop: two quads by a long diagonal, or three around a centre.

    Returns (new_points, quads, worst scaled Jacobian) or None.
    """
    best = None
    for i in range(3):
        r = np.roll(h, -i)
        q = np.array([r[[0, 1, 2, 3]], r[[3, 4, 5, 0]]], np.int64)
        w = _min_sj(points, q)
        if w > 1e-3 and (best is None or w > best[2]):
            best = (np.zeros((0, 2)), q, w)
    base = len(points)
    c = points[h].mean(axis=0)
    allp = np.vstack([points, c])
    for i in range(2):
        r = np.roll(h, -i)
        q = np.array([[r[0], r[1], r[2], base], [r[2], r[3], r[4], base],
                      [r[4], r[5], r[0], base]], np.int64)
        w = _min_sj(allp, q)
        if w > 1e-3 and (best is None or w > best[2]):
            best = (c[None], q, w)
    return best


def merge_close(points, quads, loop):
    """Close a four-edge loop with a neighbouring quad as a hexagon split.

    Returns (quad to drop, new points, quads, worst scaled Jacobian) or None.
    """
    m = len(loop)
    if m != 4:
        return None
    best = None
    loopl = [int(v) for v in loop]
    # quads containing a reversed loop edge
    for k in range(4):
        a, b = loopl[k], loopl[(k + 1) % 4]
        hit = np.nonzero(((quads == b) & (np.roll(quads, -1, axis=1) == a)).any(axis=1))[0]
        for qi in hit:
            hexa = _union_hexagon(loopl, k, [int(v) for v in quads[qi]])
            if hexa is None:
                continue
            res = hexagon_split(points, hexa)
            if res is not None and (best is None or res[2] > best[3]):
                best = (qi, res[0], res[1], res[2])
    return best


def _close_small(points, quads, boundary, loop, counts, good_only=False):
    """Pillow (four edges) or triangle split (more) of the loop itself, or None."""
    floor = 0.15 if good_only else 1e-3
    if len(loop) == 6:
        hx = hexagon_split(points, loop)
        if hx is not None and hx[2] > floor:
            counts["hexagon"] = counts.get("hexagon", 0) + 1
            return (np.vstack([points, hx[0]]), np.vstack([quads, hx[1]]),
                    np.concatenate([boundary, np.zeros(len(hx[0]), boundary.dtype)]))
    if len(loop) == 4:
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


def _hole_boundary(qs, loop):
    """Directed boundary (interior on the left) of the selected quads plus the loop's hole."""
    cnt: dict[tuple[int, int], int] = {}
    order = []
    for q in qs:
        for k in range(4):
            e = (int(q[k]), int(q[(k + 1) % 4]))
            order.append(e)
            cnt[e] = cnt.get(e, 0) + 1
    m = len(loop)
    for k in range(m):
        e = (int(loop[k]), int(loop[(k + 1) % m]))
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
                  advance_fn, *, threshold: float = 0.3, max_patches: int = 2000):
    """Re-mesh the patch around each quad whose scaled Jacobian is below ``threshold``.

    The patch (the bad quad and the quads sharing a vertex with it, same region) is
    removed and its hole meshed again by the advancing front, from a fresh start; the new
    patch is kept only when its worst scaled Jacobian beats the old one. Fixed (boundary)
    vertices stay where they are. Returns (points, quads, region, number of patches replaced).
    """
    from .quality import per_quad_scaled_jacobian

    sj = per_quad_scaled_jacobian(points, quads)
    bad = np.argsort(sj)
    bad = bad[sj[bad] < threshold][:max_patches]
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
    for qi in bad:
        if touched[qi]:
            continue
        verts = quads[qi]
        patch = np.unique(np.concatenate([vq[starts[v]:starts[v + 1]] for v in verts]))
        patch = patch[(region[patch] == region[qi]) & alive[patch] & ~touched[patch]]
        if qi not in patch:
            continue
        swap = _swap(points, quads, region, alive, touched, vq, starts, qi)
        if swap is not None and swap[2] > float(sj[qi]) + 0.05:
            nb, q, _, newp = swap
            q = q.copy()
            isnew = q >= n
            q[isnew] = q[isnew] - n + base
            base += len(newp)
            new_pts.append(newp)
            new_quads.append(q)
            new_region.extend([int(region[qi])] * len(q))
            alive[[qi, nb]] = False
            touched[[qi, nb]] = True
            replaced += 1
            continue
        edges = _hole_boundary(quads[patch], np.zeros(0, np.int64))
        loops = chain_loops(edges, points)
        if loops is None or len(loops) != 1 or len(loops[0]) % 2:
            continue
        loop = loops[0]
        if len(set(loop.tolist())) != len(loop):
            continue
        old = float(sj[patch].min())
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
        if res is not None and not res.remaining and len(res.quads):
            newp = res.points[n:]
            allp = np.vstack([points, newp])
            w = _min_sj(allp, res.quads)
            if best is None or w > best[2]:
                best = (newp, res.quads, w)
        if best is None or best[2] <= old + 0.05:
            continue
        newp, q, _ = best
        # renumber the patch's new vertices into the global list
        q = q.copy()
        isnew = q >= n
        q[isnew] = q[isnew] - n + base
        base += len(newp)
        new_pts.append(newp)
        new_quads.append(q)
        new_region.extend([int(region[qi])] * len(q))
        alive[patch] = False
        touched[patch] = True
        replaced += 1
    if not replaced:
        return points, quads, region, 0
    points = np.vstack([points] + new_pts)
    quads = np.vstack([quads[alive]] + new_quads)
    region = np.concatenate([region[alive], np.array(new_region, region.dtype)])
    return points, quads, region, replaced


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

    Returns (neighbour, quads, worst scaled Jacobian of the pair's replacement, new points)
    or None.
    """
    q = [int(v) for v in quads[qi]]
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
            hx = hexagon_split(points, hexa)
            if hx is not None and (best is None or hx[2] > best[2]):
                best = (int(nb), hx[1], hx[2], hx[0])
    return best
