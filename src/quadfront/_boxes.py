"""Candidate pairs of intersecting bounding boxes (the validator's broad phase), in chunks.

A uniform grid over the boxes; the pairs of each grid cell are expanded ``PAIR_CHUNK`` at a
time, so the memory the expansion takes stays bounded whatever the mesh's size (the pairs
and their order are those of one expansion of everything).
"""
from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from .quality import _max4, _min4

__all__ = ["PAIR_CHUNK", "box_pairs", "chunks", "quad_boxes"]

PAIR_CHUNK = 1 << 18
"""Candidate pairs expanded (and tested) at a time."""


def chunks(n: int, size: int | None = None) -> Iterator[slice]:
    """Consecutive slices covering ``range(n)``, ``size`` (default ``PAIR_CHUNK``) long."""
    size = PAIR_CHUNK if size is None else size
    for s in range(0, n, size):
        yield slice(s, min(s + size, n))


def _ids(n: int) -> np.dtype:
    """The narrowest of int32 / int64 that holds ids below ``n``."""
    return np.dtype(np.int32) if n < 2**31 - 1 else np.dtype(np.int64)


def quad_boxes(p: np.ndarray, qs: np.ndarray, pad: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounding boxes ``lo, hi`` ``(m, 2)`` of quads, grown by ``pad``."""
    lo = np.empty((len(qs), 2))
    hi = np.empty((len(qs), 2))
    for d in range(2):
        c = p[:, d][qs]
        lo[:, d] = _min4(c.T) - pad
        hi[:, d] = _max4(c.T) + pad
    return lo, hi


def _grid_entries(lo: np.ndarray, hi: np.ndarray, origin: np.ndarray, cell: float, ny: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(box id, cell id) for every grid cell every box touches, sorted by cell id (the
    entries' cells computed ``PAIR_CHUNK`` at a time)."""
    i0 = np.floor((lo - origin) / cell).astype(np.int64)
    w = np.floor((hi - origin) / cell).astype(np.int64) - i0 + 1
    cnt = w[:, 0] * w[:, 1]
    start = np.cumsum(cnt) - cnt                 # each box's first entry
    n_cells = int((i0[:, 0] + w[:, 0]).max() + 1) * ny
    owner = np.repeat(np.arange(len(cnt), dtype=_ids(len(cnt))), cnt)
    cell_id = np.empty(owner.size, _ids(n_cells))
    for s in chunks(owner.size):                 # entry e is cell k = e - start of its box
        o = owner[s]
        k = np.arange(s.start, s.stop) - start[o]
        wx = w[o, 0]
        cell_id[s] = (i0[o, 0] + k % wx) * ny + (i0[o, 1] + k // wx)
    order = np.argsort(cell_id, kind="stable")
    return owner[order], cell_id[order]


def _n_cells(lo: np.ndarray, hi: np.ndarray, origin: np.ndarray, cell: float) -> int:
    w = np.floor((hi - origin) / cell) - np.floor((lo - origin) / cell) + 1
    return int((w[:, 0] * w[:, 1]).sum())


def box_pairs(lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray | None = None,
              hi_b: np.ndarray | None = None, chunk: int | None = None, each=None):
    """Index pairs ``(i, j)`` (int64) of intersecting closed boxes ``a[i]``, ``b[j]``, each
    pair once.

    Boxes are binned in a uniform grid sized by the median extent of ``b`` (coarsened until the
    bins stay few); a pair is kept only in the cell holding the lower-left corner of the two
    boxes' intersection. Without ``b`` it is a self-join of ``a`` returning ``i < j``. The
    candidate pairs are expanded about ``chunk`` (default ``PAIR_CHUNK``) at a time; with
    ``each`` the pairs are never gathered: ``each(i, j)`` is called on those of every chunk,
    in order, and the list of what it returns is returned.
    """
    chunk = PAIR_CHUNK if chunk is None else chunk
    self_join = lo_b is None
    if self_join:
        lo_b, hi_b = lo_a, hi_a
    if len(lo_a) == 0 or len(lo_b) == 0:
        return [] if each is not None else (np.empty(0, np.int64), np.empty(0, np.int64))
    origin = np.minimum(lo_a.min(axis=0), lo_b.min(axis=0))
    top = np.maximum(hi_a.max(axis=0), hi_b.max(axis=0))
    span = float((top - origin).max()) or 1.0
    cell = max(float(np.median((hi_b - lo_b).max(axis=1))),
               span / np.sqrt(len(lo_a) + len(lo_b)))
    budget = 8 * (len(lo_a) + len(lo_b)) + 1024
    while _n_cells(lo_a, hi_a, origin, cell) + (
            0 if self_join else _n_cells(lo_b, hi_b, origin, cell)) > budget:
        cell *= 2.0
    ny = int(np.floor((top[1] - origin[1]) / cell)) + 2
    own_a, cell_a = _grid_entries(lo_a, hi_a, origin, cell, ny)
    if self_join:
        own_b, cell_b = own_a, cell_a
    else:
        own_b, cell_b = _grid_entries(lo_b, hi_b, origin, cell, ny)

    def partners(s: int, e: int) -> tuple[np.ndarray, np.ndarray]:
        """Entries s..e-1 of a: the first entry of b each meets, and how many."""
        if self_join:  # entry p meets the later entries of its cell: each pair once per cell
            first = np.arange(s + 1, e + 1)
            return first, np.searchsorted(cell_a, cell_a[s:e], side="right") - first
        first = np.searchsorted(cell_b, cell_a[s:e], side="left")
        return first, np.searchsorted(cell_b, cell_a[s:e], side="right") - first

    lo_a, hi_a, lo_b, hi_b = (np.ascontiguousarray(v.T) for v in (lo_a, hi_a, lo_b, hi_b))
    out_i, out_j = [np.empty(0, np.int64)], [np.empty(0, np.int64)]
    s = 0
    while s < cell_a.size:   # entries s..e-1: at most ``chunk`` pairs (or one entry's)
        e = min(s + max(1, chunk // 4), cell_a.size)
        first, c = partners(s, e)
        ends = np.cumsum(c)
        if ends[-1] > chunk and e - s > 1:
            e = s + max(1, int(np.searchsorted(ends, chunk, side="right")))
            first, c, ends = first[:e - s], c[:e - s], ends[:e - s]
        rows = np.repeat(np.arange(s, e), c)
        offs = np.arange(rows.size) - np.repeat(ends - c - first, c)   # partner entries
        i = own_a[rows].astype(np.int64)
        j = own_b[offs].astype(np.int64)
        here = cell_a[rows]
        del offs, rows
        if self_join:
            i, j = np.minimum(i, j), np.maximum(i, j)
        lx = np.maximum(lo_a[0][i], lo_b[0][j])
        ly = np.maximum(lo_a[1][i], lo_b[1][j])
        keep = (lx <= np.minimum(hi_a[0][i], hi_b[0][j])) & (ly <= np.minimum(hi_a[1][i],
                                                                             hi_b[1][j]))
        ref = (np.floor((lx - origin[0]) / cell).astype(np.int64) * ny
               + np.floor((ly - origin[1]) / cell).astype(np.int64))
        keep &= ref == here
        if self_join:
            keep &= i != j
        if each is not None:
            out_i.append(each(i[keep], j[keep]))
        else:
            out_i.append(i[keep])
            out_j.append(j[keep])
        s = e
    if each is not None:
        return out_i[1:]
    return np.concatenate(out_i), np.concatenate(out_j)
