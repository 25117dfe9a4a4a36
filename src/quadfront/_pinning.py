"""Embedded points inside a region: the nearest free mesh vertex moved onto each, then held.

Right after the engine (before smoothing), for each point the free vertices (not seeds, not
on a boundary, not pinned already) of its region nearest to it are tried, ``CANDIDATES`` of
them: the vertex moves onto the point if every quad around it stays strictly convex and its
star still wraps once around it; of those, the one whose quads keep the best worst scaled
Jacobian wins. The pinned vertices are renumbered to follow the seeds, so the post-processing
holds them like seeds (smoothing and max-min moves never move them, the clean-up never merges
them, a re-meshed patch never swallows one) while it smooths the quads around them. A point
that no candidate can take is reported back; the mesher then cuts a chord through it instead
(``quadfront._cuts.point_chord``).
"""
from __future__ import annotations

import numpy as np

from quadfront.geometry import wraps_once
from quadfront.smoothing import scaled_jacobian_min
from quadfront.topology import boundary_vertex_mask

__all__ = ["CANDIDATES", "pin"]

CANDIDATES = 16
"""Free vertices tried per point, nearest first."""


def pin(points: np.ndarray, quads: np.ndarray, region: np.ndarray, n_fixed: int,
        targets: list, parent_edge: dict):
    """``(points, quads, parent_edge, n_fixed, failed)``: the mesh with a vertex on each target
    ``(constraint index, xy, region)`` (``region``: the region of each quad), those vertices
    renumbered right after the first ``n_fixed`` (which stay) and counted into ``n_fixed``;
    ``failed`` lists the constraint indices no vertex could take."""
    points = points.copy()
    n = len(points)
    free = np.ones(n, bool)
    free[:n_fixed] = False
    free &= ~boundary_vertex_mask(quads, n)
    flat = quads.ravel()
    order = np.argsort(flat, kind="stable")
    starts = np.searchsorted(flat[order], np.arange(n + 1))
    region_of_vertex = np.full(n, -1)
    region_of_vertex[flat] = np.repeat(region, 4)
    chosen: list[int] = []
    failed: list[int] = []
    for k, xy, r in targets:
        cand = np.flatnonzero(free & (region_of_vertex == r))
        if not len(cand):
            failed.append(k)
            continue
        d = np.hypot(*(points[cand] - xy).T)
        near = cand[np.argsort(d)[:CANDIDATES]]
        best = None
        for v in near.tolist():
            star = quads[order[starts[v]:starts[v + 1]] // 4]
            if (region_of_vertex[star.ravel()] < 0).any():
                continue
            old = points[v].copy()
            points[v] = xy
            worst = float(scaled_jacobian_min(points, star).min())
            ok = worst > 0 and wraps_once(points, star, v)
            points[v] = old
            if ok and (best is None or worst > best[0]):
                best = (worst, v)
        if best is None:
            failed.append(k)
            continue
        v = best[1]
        points[v] = xy
        free[v] = False
        chosen.append(v)
    if not chosen:
        return points, quads, parent_edge, n_fixed, failed
    rest = np.setdiff1d(np.arange(n_fixed, n), chosen)
    new_order = np.concatenate([np.arange(n_fixed), chosen, rest])
    new_id = np.empty(n, np.int64)
    new_id[new_order] = np.arange(n)
    edges = {(int(min(new_id[a], new_id[b])), int(max(new_id[a], new_id[b]))): e
             for (a, b), e in parent_edge.items()}
    return points[new_order], new_id[quads], edges, n_fixed + len(chosen), failed
