"""Mesh connectivity: edges, valence, boundary edges and vertices, loops of edges. One copy each.

Quads are ``(m, 4)`` int, counter-clockwise; side ``i`` of a quad runs from corner ``i`` to
corner ``i + 1``. An edge is *boundary* when it is not shared by exactly two quads (on a valid
mesh: used by one quad).
"""
from __future__ import annotations

import numpy as np

__all__ = ["boundary_edges", "boundary_vertex_mask", "edge_keys", "unique_edges", "valence"]

_NEXT = np.array([1, 2, 3, 0])


def _as_quads(quads: np.ndarray) -> np.ndarray:
    return np.asarray(quads, dtype=np.int64).reshape(-1, 4)


def edge_keys(quads: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Undirected key ``min * n + max`` per quad side ``(4m,)``, and its ends ``a -> b``."""
    a = quads.ravel()
    b = quads[:, _NEXT].ravel()
    return np.minimum(a, b) * n + np.maximum(a, b), a, b


def unique_edges(quads: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Distinct undirected edges ``(e, 2)`` (low id first, sorted) and how many quad sides use each."""
    keys = edge_keys(_as_quads(quads), n)[0]
    if keys.size == 0:
        return np.empty((0, 2), dtype=np.int64), np.empty(0, dtype=np.int64)
    keys = np.sort(keys, kind="stable")           # timsort: fast on the runs a mesher leaves
    starts = np.flatnonzero(np.concatenate(([True], keys[1:] != keys[:-1])))
    counts = np.diff(np.append(starts, keys.size))
    uniq = keys[starts]
    return np.stack([uniq // n, uniq % n], axis=1), counts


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
    edges, counts = unique_edges(qs, n)
    once = edges[counts == 1]
    once_keys = once[:, 0] * n + once[:, 1]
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
