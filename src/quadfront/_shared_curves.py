"""Regions that share boundary curves: one coordinate per shared vertex, on both sides.

`domain.load` runs these on the rings of a multi-region domain: vertices of different regions
closer than the snapping tolerance get one coordinate, a vertex lying on another region's
edge is inserted into that edge, and the vertices shared by several regions are marked (the
cleaning keeps them).
"""
from __future__ import annotations

import numpy as np
import shapely

__all__ = ["node_across_regions", "shared_mask", "snap_across_regions"]


class _DisjointSet:
    def __init__(self, n: int) -> None:
        self.parent = list(range(n))

    def find(self, i: int) -> int:
        root = i
        while self.parent[root] != root:
            root = self.parent[root]
        while self.parent[i] != root:
            self.parent[i], i = root, self.parent[i]
        return root

    def union(self, i: int, j: int) -> None:
        ri, rj = self.find(i), self.find(j)
        if ri != rj:
            self.parent[max(ri, rj)] = min(ri, rj)


def snap_across_regions(
    rings: list[np.ndarray], owner: np.ndarray, tol: float
) -> list[np.ndarray]:
    """Give vertices of different regions closer than tol one coordinate (the first one's)."""
    pts = np.concatenate(rings)
    region = np.repeat(owner, [len(r) for r in rings])
    geoms = shapely.points(pts)
    i, j = shapely.STRtree(geoms).query(geoms, predicate="dwithin", distance=tol)
    sel = (i < j) & (region[i] != region[j]) & (pts[i] != pts[j]).any(axis=1)
    if not sel.any():
        return rings
    ds = _DisjointSet(len(pts))
    for a, b in zip(i[sel].tolist(), j[sel].tolist()):
        ds.union(a, b)
    touched = np.unique(np.concatenate([i[sel], j[sel]]))
    roots = np.array([ds.find(int(t)) for t in touched])
    pts = pts.copy()
    pts[touched] = pts[roots]
    return np.split(pts, np.cumsum([len(r) for r in rings])[:-1])


def node_across_regions(
    rings: list[np.ndarray], owner: np.ndarray, tol: float
) -> list[np.ndarray]:
    """Insert every vertex lying within tol on another region's edge into that edge."""
    sizes = np.array([len(r) for r in rings])
    pts = np.concatenate(rings)
    v_region = np.repeat(owner, sizes)
    starts = pts
    ends = np.concatenate([np.roll(r, -1, axis=0) for r in rings])
    e_ring = np.repeat(np.arange(len(rings)), sizes)
    e_local = np.concatenate([np.arange(n) for n in sizes])
    lines = shapely.linestrings(np.stack([starts, ends], axis=1))
    vi, ei = shapely.STRtree(lines).query(shapely.points(pts), predicate="dwithin", distance=tol)
    sel = v_region[vi] != owner[e_ring[ei]]
    vi, ei = vi[sel], ei[sel]
    if len(vi) == 0:
        return rings
    p, a, b = pts[vi], starts[ei], ends[ei]
    ab = b - a
    t = ((p - a) * ab).sum(axis=1) / (ab * ab).sum(axis=1)
    interior = (np.hypot(*(p - a).T) > tol) & (np.hypot(*(p - b).T) > tol) & (t > 0.0) & (t < 1.0)
    vi, ei, t = vi[interior], ei[interior], t[interior]
    if len(vi) == 0:
        return rings
    out = list(rings)
    for k in np.unique(e_ring[ei]).tolist():
        m = e_ring[ei] == k
        new_pts = pts[vi[m]]
        keys = e_local[ei[m]] + t[m]
        # the same point may arrive from several regions (already snapped to one coordinate)
        _, first = np.unique(np.column_stack([keys, new_pts]), axis=0, return_index=True)
        new_pts, keys = new_pts[first], keys[first]
        all_pts = np.concatenate([rings[k], new_pts])
        all_keys = np.concatenate([np.arange(len(rings[k]), dtype=np.float64), keys])
        out[k] = all_pts[np.argsort(all_keys, kind="stable")]
    return out


def shared_mask(rings: list[np.ndarray], owner: np.ndarray) -> list[np.ndarray]:
    """Per ring, True where the exact coordinate is also a vertex of another region."""
    sizes = [len(r) for r in rings]
    pts = np.concatenate(rings)
    region = np.repeat(owner, sizes)
    order = np.lexsort((region, pts[:, 1], pts[:, 0]))
    p, reg = pts[order], region[order]
    new_point = np.concatenate([[True], (p[1:] != p[:-1]).any(axis=1)])
    group = np.cumsum(new_point) - 1
    new_pair = new_point | np.concatenate([[True], reg[1:] != reg[:-1]])
    n_regions = np.bincount(group[new_pair], minlength=group[-1] + 1)
    shared = np.empty(len(pts), dtype=bool)
    shared[order] = n_regions[group] > 1
    return np.split(shared, np.cumsum(sizes)[:-1])
