"""Mesh connectivity: edges, valence, boundary edges and vertices, loops of edges, rings of
quads around vertices. One copy each.

Quads are ``(m, 4)`` int, counter-clockwise; side ``i`` of a quad runs from corner ``i`` to
corner ``i + 1``. An edge is *boundary* when it is not shared by exactly two quads (on a valid
mesh: used by one quad).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["boundary_edges", "boundary_vertex_mask", "chain_loops", "edge_keys", "hole_boundary",
           "quads_within", "unique_edges", "valence"]

_NEXT = np.array([1, 2, 3, 0])


def _as_quads(quads: np.ndarray) -> np.ndarray:
    return np.asarray(quads, dtype=np.int64).reshape(-1, 4)


def edge_keys(quads: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Undirected key ``min * n + max`` per quad side ``(4m,)``, and its ends ``a -> b``."""
    a = quads.ravel()
    b = quads[:, _NEXT].ravel()
    keys = np.minimum(a, b)
    keys *= n
    keys += np.maximum(a, b)
    return keys, a, b


def unique_edges(quads: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct undirected edges ``(e, 2)`` (low id first, sorted) and how many quad sides use each."""
    keys = edge_keys(_as_quads(quads), n)[0]
    if keys.size == 0:
        return np.empty((0, 2), dtype=np.int64), np.empty(0, dtype=np.int64)
    uniq, counts = _sorted_counts(keys)
    return np.stack([uniq // n, uniq % n], axis=1), counts


def _sorted_counts(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct values of ``keys`` (a fresh array, sorted in place) and their counts."""
    keys.sort(kind="stable")                      # timsort: fast on the runs a mesher leaves
    starts = np.flatnonzero(np.concatenate(([True], keys[1:] != keys[:-1])))
    counts = np.diff(np.append(starts, keys.size))
    return keys[starts], counts


def boundary_edges(quads: np.ndarray) -> np.ndarray:
    """Edges used by exactly one quad, ``(k, 2)`` int64, oriented as in their quad.

    Rows come in quad order, then corner order; for a counter-clockwise mesh the domain lies on
    the left of each edge.
    """
    qs = _as_quads(quads)
    if qs.size == 0:
        return np.empty((0, 2), dtype=np.int64)
    n = int(qs.max()) + 1
    keys, a, b = edge_keys(qs, n)
    uniq, counts = _sorted_counts(keys.copy())
    once_keys = uniq[counts == 1]                 # the keys min * n + max used once, sorted
    del uniq, counts
    pos = np.searchsorted(once_keys, keys)
    pos[pos == once_keys.size] = 0
    hit = once_keys[pos] == keys if once_keys.size else np.zeros(keys.size, dtype=bool)
    return np.stack([a[hit], b[hit]], axis=1)


def valence(quads: np.ndarray, n: int) -> np.ndarray:
    """Valence per vertex ``(n,)``: the number of distinct mesh edges incident to it."""
    edges, _ = unique_edges(quads, n)
    return np.bincount(edges.ravel(), minlength=n).astype(np.int64)


def boundary_vertex_mask(quads: np.ndarray, n: int) -> np.ndarray:
    """Vertices on an edge not shared by exactly two quads (the mesh boundary), ``(n,)`` bool."""
    edges, counts = unique_edges(quads, n)
    mask = np.zeros(n, dtype=bool)
    mask[edges[counts != 2].ravel()] = True
    return mask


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


def hole_boundary(qs, loop, extra=()):
    """Directed boundary (interior on the left) of the selected quads plus the loops' holes."""
    cnt: dict[tuple[int, int], int] = {}
    order = []
    for q in np.asarray(qs, np.int64).reshape(-1, 4).tolist():
        for k in range(4):
            e = (q[k], q[(k + 1) % 4])
            order.append(e)
            cnt[e] = cnt.get(e, 0) + 1
    for lp in (loop, *extra):
        lp = np.asarray(lp, np.int64).tolist()
        m = len(lp)
        for k in range(m):
            e = (lp[k], lp[(k + 1) % m])
            order.append(e)
            cnt[e] = cnt.get(e, 0) + 1
    return [e for e in order if (e[1], e[0]) not in cnt]


def quads_within(quads: np.ndarray, verts, rings: int) -> np.ndarray:
    """Rows of the quads within ``rings`` vertex rings of ``verts`` (rings 1: the quads at
    them), ascending: every quad at a vertex within rings - 1 of them is among them."""
    verts = np.asarray(verts, np.int64)
    if not len(quads):
        return np.zeros(0, np.int64)
    mark = np.zeros(max(int(quads.max()), int(verts.max())) + 1, np.bool_)
    mark[verts] = True
    return _quads_within_kernel(np.ascontiguousarray(quads, np.int64), mark, rings)


@njit(cache=True)
def _quads_within_kernel(quads, mark, rings):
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
