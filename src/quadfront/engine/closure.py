"""Closures of the front loops the advancing loop could not close (the last resorts).

0. *Small loops first* (``_close_small``): a four-edge loop is closed by its own quad with
   its free vertices and their neighbours untangled (``untangle_close``; a loop vertex that
   would be left a doublet is dropped first), else merged with a neighbouring quad into a
   hexagon and split (``merge_close``); a six-edge loop is split (``hexagon_split``).
1. *Re-advance*: remove the quads around the loop (one, two, three rings), and run the
   advancing front again on the larger hole, from a fresh start (``advance_patch``).
2. *Triangle split* (``splits.triangle_split``): every other loop vertex makes a coarse
   polygon; its constrained Delaunay triangles are each split into three quads around the
   centroid. Used only when every quad is strictly convex.
3. *Local split* (``splits.local_split``): its hole, grown by rings of quads only as far as
   needed, filled by the parity split of its constrained Delaunay triangles. The region-wide
   split (``splits.region_split``) is left for a region where even that fails.
All are counted in the report. Step 0 is common where many fronts meet (the paper's lake
under ``rules``: 74 of its 103 closures by its own quad); the others are rare.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import MeshingError
from ..geometry import wraps_once_all
from ..optimize import optimize_worst
from ..topology import chain_loops, hole_boundary, quads_within
from .advance import EngineResult, advance
from .splits import _min_sj_kernel, corner_sines, local_split, min_sj, pillow, triangle_split

__all__ = ["advance_patch", "close_one", "close_remaining", "hexagon_split", "loop_sizes", "merge_close",
           "union_hexagon", "untangle_close"]


def advance_patch(points: np.ndarray, loops: list[np.ndarray], boundary: np.ndarray,
                  sizes: np.ndarray, max_size: float, policy, size_cells: int | None = None
                  ) -> EngineResult:
    """The advancing loop with the bound ``policy`` on a hole left by removed quads, from a
    fresh start.

    Normalised coordinates; ``sizes`` are the seed sizes of the loop vertices (``loop_sizes``).
    ``size_cells`` bounds the size-field grid (None: the engine's default; a region's
    leftover loops pass ``leftover_cells``, a re-meshed quality patch a small one).
    """
    e = max(64, int(4 * sum(len(lp) for lp in loops) ** 2 / 16))
    cell = 2.0 * float(np.median(sizes[np.concatenate(loops)]))
    extra = {} if size_cells is None else {"size_cells": size_cells}
    return advance(points, loops, boundary, expected_quads=e, cell=cell,
                   seed_size=np.maximum(sizes, 1e-12), max_size=max_size, policy=policy, **extra)


def close_remaining(points, quads, remaining, boundary, max_size, counts, *, policy, depth=0,
                    cheap=False, size_cells=None):
    """Close every remaining loop; returns (points, quads, boundary). Raises MeshingError if
    impossible. ``counts`` (closure name -> count) is updated; every re-advance
    (``advance_patch``) runs the bound ``policy`` with ``size_cells``.

    ``size_cells`` None: ``leftover_cells`` of the hole re-advanced.

    ``cheap``: only the closures of a loop by itself that leave good quads (``_close_small``
    with ``good_only``: hexagon split, own quad, hexagon merge); a loop they cannot close
    raises. A re-meshed candidate patch is closed so: its quality is judged anyway, and the
    re-advances and splits below cost orders of magnitude more on sliver-rich meshes.
    """
    consumed: set[int] = set()
    for li, loop in enumerate(remaining):
        if li in consumed:
            continue
        points, quads, boundary = close_one(points, quads, boundary, loop, li, remaining,
                                            consumed, max_size, counts, policy=policy,
                                            depth=depth, cheap=cheap, size_cells=size_cells)
    return points, quads, boundary


def close_one(points, quads, boundary, loop, li, remaining, consumed, max_size, counts, *,
              policy, depth=0, cheap=False, size_cells=None, last_resort=True):
    """``close_remaining``'s closure of the loop ``remaining[li]``: (points, quads, boundary).
    ``consumed`` receives the ids of the other loops a local split meshed with it;
    ``last_resort`` False: no local split (it may mesh the other loops), MeshingError instead."""
    done = False
    small = _close_small(points, quads, boundary, loop, counts, good_only=depth == 0 or cheap)
    if small is not None:
        return small
    if cheap:
        raise MeshingError(f"no cheap closure of a front loop of {len(loop)} edges")
    for rings in ((1, 2, 3) if depth < 2 else ()):
        sel = quads_within(quads, loop, rings)
        edges = hole_boundary(quads[sel], loop)
        loops = chain_loops(edges, points)
        if not loops or any(len(lp) % 2 for lp in loops):
            continue
        sizes = loop_sizes(points, loops)
        keep = np.ones(len(quads), bool)
        keep[sel] = False
        cells = size_cells if size_cells is not None else leftover_cells(loops)
        res = advance_patch(points, loops, boundary, sizes, max_size, policy, cells)
        newp = res.points[len(points):]
        p2 = np.vstack([points, newp])
        b2 = np.concatenate([boundary, np.zeros(len(newp), boundary.dtype)])
        q2 = _stack(quads, keep, res.quads)
        ok = True
        if res.remaining:
            try:
                p2, q2, b2 = close_remaining(p2, q2, res.remaining, b2, max_size, counts,
                                             policy=policy, depth=depth + 1,
                                             size_cells=size_cells)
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
            quads = _stack(quads, keep, q)
            counts["triangle_split"] = counts.get("triangle_split", 0) + 1
            done = True
            break
    if not done and depth == 0:
        small = _close_small(points, quads, boundary, loop, counts)
        if small is not None:
            points, quads, boundary = small
            done = True
    if not done and depth == 0 and last_resort:
        others = [(j, remaining[j]) for j in range(li + 1, len(remaining))
                  if j not in consumed]
        local = local_split(points, quads, loop, others)
        if local is not None:
            newp, q, keep, used = local
            consumed.update(used)
            points = np.vstack([points, newp])
            boundary = np.concatenate([boundary, np.zeros(len(newp), boundary.dtype)])
            quads = _stack(quads, keep, q)
            counts["local_split"] = counts.get("local_split", 0) + 1
            done = True
    if not done:
        xy = points[loop].mean(axis=0)
        raise MeshingError(f"could not close a front loop of {len(loop)} edges near "
                           f"({xy[0]:.4g}, {xy[1]:.4g})")
    return points, quads, boundary


#: while ``local_close`` closes a loop on a window: id(quad array) -> (the array, each row's
#: row in the window, -1 for a new quad), kept by ``_stack`` for every array it makes
_TAGS: dict | None = None


def _stack(quads: np.ndarray, keep: np.ndarray | None, new: np.ndarray) -> np.ndarray:
    """``quads[keep]`` (every row when ``keep`` is None) with the ``new`` quads after them:
    the one way a closure changes the quad array."""
    out = np.vstack([quads if keep is None else quads[keep], new])
    if _TAGS is not None and id(quads) in _TAGS:
        tags = _TAGS[id(quads)][1]
        _TAGS[id(out)] = (out, np.concatenate([tags if keep is None else tags[keep],
                                               np.full(len(new), -1, np.int64)]))
    return out


def leftover_cells(loops: list[np.ndarray]) -> int:
    """Size-field grid (cells a side) of a re-advanced leftover hole: 4 per boundary edge,
    200 to 1500. A hole of L edges is about L / 4 quads across, so that is 16 cells per quad
    or more; the engine's default 1500 cost up to 9 ms of sweeps per re-advance of a
    100-edge hole on the sharp paper-style polygons."""
    return min(1500, max(200, 4 * sum(len(lp) for lp in loops)))


def _close_small(points, quads, boundary, loop, counts, good_only=False):
    """Close the loop by itself, or None: a six-edge loop by a hexagon split, a four-edge one
    by its own quad (``untangle_close``) or a hexagon merge with a neighbour; unless
    ``good_only``, then a triangle split (more than four edges) or a pillow."""
    floor = 0.15 if good_only else 1e-3
    if len(loop) == 6:
        hx = hexagon_split(points, loop)
        if hx is not None and hx[2] > floor:
            counts["hexagon"] = counts.get("hexagon", 0) + 1
            return (np.vstack([points, hx[0]]), _stack(quads, None, hx[1]),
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
            return (np.vstack([points, newp]), _stack(quads, keep, q),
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
    return (np.vstack([points, newp]), _stack(quads, None, q),
            np.concatenate([boundary, np.zeros(len(newp), boundary.dtype)]))


#: the worst scaled Jacobian an untangled loop must leave around it, at every depth (the
#: merge's floor at depth 0; the smoothing and the worst quads' re-meshes that follow raise
#: what is left)
UNTANGLE_FLOOR = 0.15


#: sweeps of the max-min moves that untangle a leftover loop
UNTANGLE_SWEEPS = 6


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
        win = quads_within(quads, loop0, rings)
        loop, sub_q, kept = _drop_doublets(loop0, quads[win], boundary)
        if loop is None or len(win) - len(kept) <= rings - 2 or len(win) == len(quads):
            break
        rings = len(win) - len(kept) + 3
    if loop is None:
        return None
    q = np.vstack([sub_q, np.asarray(loop, np.int64)[None]])
    at_loop = np.flatnonzero(_rows_with(q, np.asarray(loop, np.int64)))
    ring = np.unique(q[at_loop])
    near = q[_rows_with(q, ring)]
    movable = [int(v) for v in ring[_closed_stars(near, ring, np.asarray(boundary))]]
    sel = _rows_with(q, np.array(movable, np.int64))
    sel[-1] = True      # the loop's quad is judged even when none of its vertices moves
    sub = q[sel]
    moved = points
    if movable:
        # on the patch alone (local ids): the kernel's work is the patch's, not the mesh's
        ids, local = np.unique(sub, return_inverse=True)
        fixed = ~np.isin(ids, movable)
        p_local, _ = optimize_worst(points[ids], local.reshape(sub.shape), fixed,
                                    threshold=0.5, rings=1, sweeps=UNTANGLE_SWEEPS)
        moved = points.copy()
        moved[ids] = p_local
    w = min_sj(moved, sub)
    if w <= 0.0 or not wraps_once_all(moved, sub, np.array(movable, np.int64)):
        return None
    if len(kept) == len(win):    # no doublet dropped: every quad stays (one copy, not two)
        return moved, _stack(quads, None, q[-1:]), w
    keep = np.ones(len(quads), bool)
    keep[win] = False
    keep[win[kept]] = True
    return moved, _stack(quads, keep, q[-1:]), w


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


@njit(cache=True)
def _rows_with(quads: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Per row of ``quads``, whether it holds one of ``verts`` (``np.isin(...).any(axis=1)``
    for the handful of vertices around a loop)."""
    out = np.zeros(quads.shape[0], np.bool_)
    for r in range(quads.shape[0]):
        for j in range(quads.shape[1]):
            u = quads[r, j]
            for v in verts:
                if u == v:
                    out[r] = True
                    break
            if out[r]:
                break
    return out


@njit(cache=True)
def _closed_stars(quads: np.ndarray, verts: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    """Per vertex v of ``verts``: not on the ``boundary`` and its quads among ``quads`` close
    one fan around it (each holds v once, at least three, each edge at v in two of them)."""
    ok = np.zeros(len(verts), np.bool_)
    out = np.empty(quads.shape[0], np.int64)
    inc = np.empty(quads.shape[0], np.int64)
    for i in range(len(verts)):
        v = verts[i]
        if boundary[v]:
            continue
        m = 0
        good = True
        for r in range(quads.shape[0]):
            c = 0
            k = 0
            for j in range(4):
                if quads[r, j] == v:
                    c += 1
                    k = j
            if c == 0:
                continue
            if c != 1:
                good = False
                break
            out[m] = quads[r, (k + 1) % 4]
            inc[m] = quads[r, (k + 3) % 4]
            m += 1
        if not good or m < 3:
            continue
        so = np.sort(out[:m])
        si = np.sort(inc[:m])
        same = True
        for j in range(m):
            if so[j] != si[j] or (j and so[j] == so[j - 1]):
                same = False
                break
        ok[i] = same
    return ok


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
            hexa = union_hexagon(loopl, k, [int(v) for v in quads[qi]])
            if hexa is None:
                continue
            res = hexagon_split(points, hexa)
            if res is not None and (best is None or res[2] > best[3]):
                best = (qi, res[0], res[1], res[2])
    return best


def union_hexagon(p: list[int], k: int, n: list[int]) -> np.ndarray | None:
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


LADDER_MARGIN = 0.1


_LADDER_ROT = np.array([np.roll(np.arange(6), -i) for i in range(6)])


def hexagon_split(points: np.ndarray, h: np.ndarray, ladder: bool = False):
    """Best valid split of a six-edge loop: two quads by a long diagonal, three around a
    centre, or (when it beats those by ``LADDER_MARGIN``) the four-quad ladder.

    Returns (new_points, quads, worst scaled Jacobian) or None.
    """
    h = np.asarray(h, np.int64)
    kind, i, w, cx, cy = _hexagon_best(points, h)
    best = None
    if kind == 0:
        r = h[_LADDER_ROT[i]]  # np.roll(h, -i)
        best = (np.zeros((0, 2)), np.array([r[[0, 1, 2, 3]], r[[3, 4, 5, 0]]], np.int64), w)
    elif kind == 1:
        r = h[_LADDER_ROT[i]]
        base = len(points)
        best = (np.array([[cx, cy]]), np.array([[r[0], r[1], r[2], base], [r[2], r[3], r[4], base],
                                                [r[4], r[5], r[0], base]], np.int64), w)
    if ladder:
        lad = _ladder_split(points, h)
        if lad is not None and lad[2] > 1e-3 and (best is None or lad[2] > best[2] + LADDER_MARGIN):
            best = lad
    return best


@njit(cache=True)
def _hexagon_best(points: np.ndarray, h: np.ndarray) -> tuple[int, int, float, float, float]:
    """The best of ``hexagon_split``'s two-quad splits (kind 0, rotation i of three) and
    three-quad splits around the centre (kind 1, rotation i of two) by ``min_sj``, as
    (kind, i, worst scaled Jacobian, centre x, centre y); kind -1 when none is above 1e-3.
    The centre is the mean of the six vertices, summed in order as numpy's mean does."""
    P = np.empty((7, 2))
    for j in range(6):
        P[j, 0] = points[h[j], 0]
        P[j, 1] = points[h[j], 1]
    sx, sy = P[0, 0], P[0, 1]
    for j in range(1, 6):
        sx += P[j, 0]
        sy += P[j, 1]
    P[6, 0] = sx / 6.0
    P[6, 1] = sy / 6.0
    kind, best_i, bw = -1, -1, 0.0
    Q = np.empty((3, 4), np.int64)
    for i in range(3):
        for j in range(4):
            Q[0, j] = (j + i) % 6
            Q[1, j] = (j + 3 + i) % 6
        w = _min_sj_kernel(P, Q[:2])
        if w > 1e-3 and (kind < 0 or w > bw):
            kind, best_i, bw = 0, i, w
    for i in range(2):
        for t in range(3):
            Q[t, 0] = (2 * t + i) % 6
            Q[t, 1] = (2 * t + 1 + i) % 6
            Q[t, 2] = (2 * t + 2 + i) % 6
            Q[t, 3] = 6
        w = _min_sj_kernel(P, Q)
        if w > 1e-3 and (kind < 0 or w > bw):
            kind, best_i, bw = 1, i, w
    return kind, best_i, bw, P[6, 0], P[6, 1]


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
    return corner_sines(Q).min(axis=(2, 3))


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


def loop_sizes(points, loops):
    sizes = np.zeros(len(points))
    for lp in loops:
        p = points[lp]
        e = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)
        sizes[lp] = 0.5 * (e + np.roll(e, 1))
    return sizes
