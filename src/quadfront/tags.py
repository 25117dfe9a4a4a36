"""Tags for solvers: which boundary ring, hole or shared curve each mesh edge lies on.

One numbering, used by ``Mesh.to_skfem`` (named boundaries), the ``.xdmf`` writer (dolfinx
facet tags) and anything else that hands a mesh to a solver:

- cell tag of a quad: its region id + 1 (as the ``.msh`` writer's physical groups);
- facet tag ``1`` "outer": boundary edges on the exterior ring of any region;
- ``2 + j`` "hole{j}": boundary edges on hole ``j`` of the domain, holes counted over the
  regions in order (region 0's holes first, in input order), so a hole filled by another region
  keeps its number but has no edges;
- then "shared{a}_{b}" (a < b): interior edges between a quad of region a and one of region b,
  one value per pair that occurs, pairs in sorted order;
- then any other tag the mesh carries in ``boundary_tag`` (not outer / hole / shared), one
  value per tag name in sorted order; such a tag wins over the ones above on its edges.

With the input domain, a boundary edge belongs to the ring of its quad's region nearest to its
midpoint. Without it, boundary edges are chained into loops: a loop turning counter-clockwise is
"outer", each clockwise one a hole (numbered by region, then lowest vertex id).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadfront.topology import edge_keys

__all__ = ["FacetTags", "cell_tags", "facet_tags"]

_STANDARD = ("outer", "hole", "shared")


@dataclass(frozen=True)
class FacetTags:
    """Tagged mesh edges: ``edges`` (k, 2) vertex ids, ``values`` (k,) int32 > 0, ``names``
    name -> value (every value that may occur, in value order; some may tag no edge)."""

    edges: np.ndarray
    values: np.ndarray
    names: dict[str, int]

    def of(self, name: str) -> np.ndarray:
        """The edges (k, 2) tagged ``name``."""
        return self.edges[self.values == self.names[name]]


def cell_tags(region: np.ndarray) -> np.ndarray:
    """The cell tag of each quad: region id + 1 (int32)."""
    return np.asarray(region, dtype=np.int32) + 1


def facet_tags(points: np.ndarray, quads: np.ndarray, region: np.ndarray | None = None, *,
               boundary_edges: np.ndarray | None = None, boundary_tag: np.ndarray | None = None,
               domain=None) -> FacetTags:
    """The facet tags of a quad mesh (see the module docstring for the numbering).

    ``domain`` (a ``quadfront.Domain``) names the rings; ``boundary_edges`` / ``boundary_tag``
    (as ``Mesh`` holds them) only contribute their tags other than outer / hole / shared.
    """
    points = np.asarray(points, dtype=np.float64)
    quads = np.asarray(quads, dtype=np.int64).reshape(-1, 4)
    region = (np.zeros(len(quads), np.int32) if region is None
              else np.asarray(region, dtype=np.int64))
    bnd, bnd_quad, shared, pairs = _sides(quads, len(points), region)
    if domain is not None and len(domain.regions) > int(region.max(initial=0)):
        ring, n_holes = _nearest_ring(points, bnd, region[bnd_quad], domain)
    else:
        ring, n_holes = _loop_ring(points, bnd, region[bnd_quad])
    names = {"outer": 1}
    names.update({f"hole{j}": 2 + j for j in range(n_holes)})
    values = [np.where(ring < 0, 1, 2 + ring)]
    edges = [bnd]
    pair_keys = sorted({tuple(p) for p in pairs.tolist()})
    for a, b in pair_keys:
        names[f"shared{a}_{b}"] = len(names) + 1
    if len(shared):
        lookup = {p: names[f"shared{p[0]}_{p[1]}"] for p in pair_keys}
        values.append(np.array([lookup[tuple(p)] for p in pairs.tolist()], dtype=np.int64))
        edges.append(shared)
    edges_all = np.vstack(edges) if edges else np.zeros((0, 2), np.int64)
    values_all = np.concatenate(values).astype(np.int32)
    if boundary_edges is not None and boundary_tag is not None:
        edges_all, values_all = _custom(edges_all, values_all, names, boundary_edges,
                                        boundary_tag, len(points))
    return FacetTags(edges=edges_all.astype(np.int64), values=values_all, names=names)


def _sides(quads: np.ndarray, n: int, region: np.ndarray):
    """Boundary edges (oriented as in their quad) with their quad, and the interior edges whose
    two quads lie in different regions with the sorted region pair."""
    if not len(quads):
        empty = np.zeros((0, 2), np.int64)
        return empty, np.zeros(0, np.int64), empty, empty
    keys, a, b = edge_keys(quads, n)
    order = np.argsort(keys, kind="stable")
    sk = keys[order]
    same_next = np.concatenate([sk[1:] == sk[:-1], [False]])
    same_prev = np.concatenate([[False], sk[1:] == sk[:-1]])
    once = order[~same_next & ~same_prev]
    once.sort()
    first = order[same_next]
    second = order[np.flatnonzero(same_next) + 1]
    r1, r2 = region[first // 4], region[second // 4]
    differ = r1 != r2
    shared = np.stack([a[first[differ]], b[first[differ]]], axis=1)
    pairs = np.sort(np.stack([r1[differ], r2[differ]], axis=1), axis=1)
    return np.stack([a[once], b[once]], axis=1), once // 4, shared, pairs


def _nearest_ring(points, edges, edge_region, domain):
    """Per boundary edge: -1 on an exterior ring, else the domain-wide hole index of the ring of
    its region nearest to its midpoint; and the number of holes."""
    import shapely

    ring = np.full(len(edges), -1, np.int64)
    mids = 0.5 * (points[edges[:, 0]] + points[edges[:, 1]])
    offset = 0
    for r, reg in enumerate(domain.regions):
        mask = edge_region == r
        if mask.any() and reg.holes:
            segs, label = [], []
            for k, coords in enumerate(reg.rings):
                c = np.asarray(coords, dtype=np.float64)
                segs.append(np.stack([c, np.roll(c, -1, axis=0)], axis=1))
                label.append(np.full(len(c), k - 1))
            tree = shapely.STRtree(shapely.linestrings(np.concatenate(segs)))
            idx = np.flatnonzero(mask)
            hit = tree.query_nearest(shapely.points(mids[idx]), all_matches=False)
            nearest = np.empty(len(idx), np.int64)
            nearest[hit[0]] = np.concatenate(label)[hit[1]]
            ring[idx] = np.where(nearest < 0, -1, nearest + offset)
        offset += len(reg.holes)
    return ring, offset


def _loop_ring(points, edges, edge_region):
    """Per boundary edge: -1 on a counter-clockwise loop, else the index of its clockwise loop
    (loops of oriented boundary edges, numbered by region, then lowest vertex id)."""
    parent = {}

    def find(v: int) -> int:
        while parent.setdefault(v, v) != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    for u, v in edges.tolist():
        parent[find(u)] = find(v)
    comp = np.array([find(u) for u in edges[:, 0].tolist()], dtype=np.int64)
    ring = np.full(len(edges), -1, np.int64)
    holes = []
    for c in np.unique(comp).tolist():
        members = comp == c
        # the loop's signed area about one of its points: exact enough far from the origin
        origin = points[edges[members][0, 0]]
        p, q = points[edges[members, 0]] - origin, points[edges[members, 1]] - origin
        if (p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]).sum() < 0:
            holes.append((int(edge_region[members].min()), int(edges[members].min()), c))
    for j, (_, _, c) in enumerate(sorted(holes)):
        ring[comp == c] = j
    return ring, len(holes)


def _custom(edges, values, names, boundary_edges, boundary_tag, n):
    """Add the tags of ``boundary_tag`` other than outer / hole / shared (they win on their
    edges)."""
    tags = np.asarray(boundary_tag, dtype=str)
    extra = sorted({t for t in tags.tolist() if t not in _STANDARD})
    if not extra:
        return edges, values
    given = np.asarray(boundary_edges, dtype=np.int64).reshape(-1, 2)
    key = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    for t in extra:
        names[t] = len(names) + 1
        mine = given[tags == t]
        mine_key = np.minimum(mine[:, 0], mine[:, 1]) * n + np.maximum(mine[:, 0], mine[:, 1])
        keep = ~np.isin(key, mine_key)
        edges, values, key = edges[keep], values[keep], key[keep]
        edges = np.vstack([edges, mine])
        values = np.concatenate([values, np.full(len(mine), names[t], np.int32)])
        key = np.concatenate([key, mine_key])
    return edges, values
