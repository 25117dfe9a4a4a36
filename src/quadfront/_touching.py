"""Touching rings: regions whose boundary passes a point twice, checked and cut into pieces.

OGC-valid input may have a hole touching the exterior or another hole at a point, and a ring
may touch itself at a point (an inverted hole, or two lobes meeting at a point). `domain.load`
nodes such touches (`node_touches`: the touching point becomes a vertex of every ring through
it, bitwise the same) and checks them (`check_touches`: the rings meet there without
crossing). `split` cuts every region whose boundary passes a point twice into pieces whose
boundaries are simple (polygons with holes, as the engine wants) with straight chords inside
the region; the pieces share the chords (bitwise identical vertices), so they mesh
conformally as separate regions, and the touching point is one vertex of the pieces around it.
`boundary_tags` and `chord_edges` map the pieces' seeds back to the user's rings and regions.
`pieces` does the same cut for a region with inner curves (embedded constraints and the chords
from their free tips, ``quadfront._cuts``): the faces of rings and curves together, each made
simple.
"""
from __future__ import annotations

import math

import numpy as np
import shapely

from quadfront.errors import DomainError, MeshingError

__all__ = [
    "boundary_tags",
    "check_touches",
    "chord_edges",
    "edges_in_two_regions",
    "node_rings",
    "node_touches",
    "pieces",
    "repeated_mask",
    "split",
]

CHORD_CLEARANCE = 1.5
"""Chords keep this many element sizes from the touching point when the region allows it."""
_MAX_CANDIDATES = 400
_MAX_CHORDS = 10_000


def _keys(xy: np.ndarray) -> np.ndarray:
    """One complex number per point: equal exactly when the coordinates are bitwise equal."""
    return np.ascontiguousarray(np.asarray(xy, np.float64) + 0.0).view(np.complex128).reshape(-1)


def node_rings(rings: list[np.ndarray], tol: float) -> list[np.ndarray]:
    """Insert every vertex lying within ``tol`` inside an edge (of any ring, its own included)
    into that edge, with the vertex's exact coordinates."""
    sizes = np.array([len(r) for r in rings])
    pts = np.concatenate(rings)
    ends = np.concatenate([np.roll(r, -1, axis=0) for r in rings])
    e_ring = np.repeat(np.arange(len(rings)), sizes)
    e_local = np.concatenate([np.arange(n) for n in sizes])
    lines = shapely.linestrings(np.stack([pts, ends], axis=1))
    vi, ei = shapely.STRtree(lines).query(shapely.points(pts), predicate="dwithin", distance=tol)
    if len(vi) == 0:
        return rings
    p, a, b = pts[vi], pts[ei], ends[ei]
    ab = b - a
    t = ((p - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), np.finfo(float).tiny)
    inside = (np.hypot(*(p - a).T) > tol) & (np.hypot(*(p - b).T) > tol) & (t > 0) & (t < 1)
    vi, ei, t = vi[inside], ei[inside], t[inside]
    if len(vi) == 0:
        return rings
    out = list(rings)
    for k in np.unique(e_ring[ei]).tolist():
        m = e_ring[ei] == k
        new_pts, keys = pts[vi[m]], e_local[ei[m]] + t[m]
        _, first = np.unique(np.column_stack([keys, new_pts]), axis=0, return_index=True)
        new_pts, keys = new_pts[first], keys[first]
        all_pts = np.concatenate([rings[k], new_pts])
        all_keys = np.concatenate([np.arange(len(rings[k]), dtype=np.float64), keys])
        out[k] = all_pts[np.argsort(all_keys, kind="stable")]
    return out


def node_touches(rings: list[np.ndarray], owner: np.ndarray, tol: float) -> list[np.ndarray]:
    """The rings with every touch within ``tol`` (a ring touching itself, a hole touching the
    exterior or another hole of its region) made a vertex of every ring through it, bitwise
    the same: vertices of different rings closer than ``tol`` snapped to one, vertices lying
    inside an edge inserted into it. Only rings that GEOS finds invalid or within ``tol`` of
    another ring of their region are searched, so clean input costs a few GEOS predicates."""
    from quadfront._shared_curves import snap_across_regions

    lines = shapely.linearrings(np.concatenate(rings),
                                indices=np.repeat(np.arange(len(rings)), [len(r) for r in rings]))
    involved = ~shapely.is_valid(shapely.polygons(lines))
    tree = shapely.STRtree(lines)
    a, b = tree.query(lines, predicate="dwithin", distance=tol)
    near = (a < b) & (owner[a] == owner[b])
    involved[a[near]] = True
    involved[b[near]] = True
    idx = np.flatnonzero(involved)
    if not len(idx):
        return rings
    sub = snap_across_regions([rings[k] for k in idx], np.arange(len(idx)), tol)
    sub = node_rings(sub, tol)
    out = list(rings)
    for k, r in zip(idx.tolist(), sub):
        out[k] = r
    return out


def repeated_mask(rings: list[np.ndarray]) -> list[np.ndarray]:
    """Per ring, True where the exact coordinate occurs more than once over all rings."""
    keys = _keys(np.concatenate(rings))
    _, inv, counts = np.unique(keys, return_inverse=True, return_counts=True)
    rep = counts[inv.reshape(-1)] > 1
    return np.split(rep, np.cumsum([len(r) for r in rings])[:-1])


def _fmt(p: np.ndarray) -> str:
    return f"({float(p[0]):.10g}, {float(p[1]):.10g})"


def check_touches(rings: list[np.ndarray], names: list[str]) -> None:
    """Raise DomainError where the rings of one region (stored orientation: the region on the
    left of every edge) meet at a vertex without touching: the boundary crosses itself there,
    or two edges run along each other.

    Around a point where the boundary passes several times, the edges leaving and arriving
    must alternate (every wedge between two consecutive edges is either all region or all
    outside); two arriving (or leaving) edges in a row mean the passes cross or nest.
    """
    sizes = [len(r) for r in rings]
    xy = np.concatenate(rings)
    ring_of = np.repeat(np.arange(len(rings)), sizes)
    keys = _keys(xy)
    _, inv, counts = np.unique(keys, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    multi = np.flatnonzero(counts[inv] > 1)
    if not len(multi):
        return
    start = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    local = np.arange(len(xy)) - start[ring_of]
    nxt = start[ring_of] + (local + 1) % np.array(sizes)[ring_of]
    prv = start[ring_of] + (local - 1) % np.array(sizes)[ring_of]
    order = multi[np.argsort(inv[multi], kind="stable")]
    groups = np.split(order, np.flatnonzero(np.diff(inv[order])) + 1)
    for g in groups:
        p = xy[g[0]]
        rays = np.concatenate([xy[nxt[g]] - p, xy[prv[g]] - p])
        kind = np.concatenate([np.ones(len(g), int), np.zeros(len(g), int)])  # 1 leaves
        owner = np.concatenate([ring_of[g], ring_of[g]])
        ang = np.arctan2(rays[:, 1], rays[:, 0])
        srt = np.argsort(ang, kind="stable")
        ang, kind, owner = ang[srt], kind[srt], owner[srt]
        tie = np.flatnonzero(np.diff(np.append(ang, ang[0] + 2 * math.pi)) <= 0)
        bad = np.flatnonzero(kind == np.roll(kind, -1))
        if len(tie) or len(bad):
            i = int(tie[0] if len(tie) else bad[0])
            a, b = int(owner[i]), int(owner[(i + 1) % len(owner)])
            a, b = max(a, b), min(a, b)
            what = "runs along" if len(tie) else "crosses"
            if a == b:
                raise DomainError(f"{names[a]} {what} itself near {_fmt(p)}")
            raise DomainError(f"{names[a]} {what} {names[b].split(' of ')[0]} near {_fmt(p)}")


# --------------------------------------------------------------------------- pieces


class _Graph:
    """The boundary of one region (its rings, region on the left) and the chords, as half-edges
    on vertices identified by exact coordinates; the faces traced with the region on the left
    (``faces``: face id -> its cycle of vertex ids), updated where a chord changes them.
    ``inner`` polylines (their vertices on the rings or on each other bitwise) are edges both
    ways, like chords."""

    def __init__(self, rings: list[np.ndarray], inner: list[np.ndarray] = ()) -> None:
        xy = np.concatenate(list(rings) + list(inner))
        uniq, first, inv = np.unique(_keys(xy), return_index=True, return_inverse=True)
        self.xy = xy[first]
        self.index = {k: i for i, k in enumerate(uniq.tolist())}
        inv = inv.reshape(-1)
        self.out: dict[int, list[int]] = {}
        self.into: dict[int, list[int]] = {}
        self.chords: set[frozenset] = set()
        start = 0
        for r in rings:
            ids = inv[start:start + len(r)].tolist()
            start += len(r)
            for a, b in zip(ids, ids[1:] + ids[:1]):
                self._add(a, b)
        known = {frozenset(e) for a in list(self.out) for e in ((a, b) for b in self.out[a])}
        for line in inner:
            ids = inv[start:start + len(line)].tolist()
            start += len(line)
            for a, b in zip(ids[:-1], ids[1:]):
                if a != b and frozenset((a, b)) not in known:
                    known.add(frozenset((a, b)))
                    self._add(a, b)
                    self._add(b, a)
                    self.chords.add(frozenset((a, b)))
        self.nxt: dict[tuple[int, int], tuple[int, int]] = {}
        for v in list(self.out):
            self._turns(v)
        self.faces: dict[int, list[int]] = {}
        self._n_faces = 0
        self._trace(list(self.nxt))

    def _add(self, a: int, b: int) -> None:
        self.out.setdefault(a, []).append(b)
        self.into.setdefault(b, []).append(a)

    def _turns(self, v: int) -> None:
        """nxt of every half-edge into v: the first leaving edge clockwise from its ray."""
        outs = self.out[v]
        if len(outs) == 1:
            for u in self.into[v]:
                self.nxt[(u, v)] = (v, outs[0])
            return
        d = self.xy[outs] - self.xy[v]
        ang = np.arctan2(d[:, 1], d[:, 0])
        srt = np.argsort(ang, kind="stable")
        angs = ang[srt]
        for u in self.into[v]:
            du = self.xy[u] - self.xy[v]
            k = int(np.searchsorted(angs, math.atan2(du[1], du[0]), side="left")) - 1
            self.nxt[(u, v)] = (v, outs[int(srt[k % len(srt)])])

    def _trace(self, starts) -> None:
        seen: set[tuple[int, int]] = set()
        for h in starts:
            if h in seen or h not in self.nxt:
                continue
            cyc = []
            while h not in seen:
                seen.add(h)
                cyc.append(h[0])
                h = self.nxt[h]
            self.faces[self._n_faces] = cyc
            self._n_faces += 1

    def vertex(self, p: np.ndarray) -> int:
        k = _keys(p[None]).tolist()[0]
        if k not in self.index:
            self.index[k] = len(self.xy)
            self.xy = np.vstack([self.xy, p[None]])
        return self.index[k]

    def junction(self, v: int) -> bool:
        return len(self.out.get(v, ())) != 1

    def free(self, a: int, b: int, shared: set) -> bool:
        """Whether a chord may end inside edge a-b (not a chord, not shared with a region)."""
        if frozenset((a, b)) in self.chords:
            return False
        return frozenset(_keys(self.xy[[a, b]]).tolist()) not in shared

    def add_chord(self, face: int, ends) -> tuple[int, int]:
        """Add the chord ``ends`` ((point, boundary edge or None) twice) inside ``face``, the
        new vertices inserted into their edges; retrace that face. Returns the chord's ids."""
        touched, ids, halves = set(), [], []
        for p, edge in ends:
            v = self.vertex(p)
            if edge is not None and v not in edge:
                a, b = edge
                self.out[a][self.out[a].index(b)] = v
                self.into[b][self.into[b].index(a)] = v
                self.out.setdefault(v, []).append(b)
                self.into.setdefault(v, []).append(a)
                self.nxt.pop((a, b), None)
                touched.update((a, b))
                halves += [(a, v), (v, b)]
            touched.add(v)
            ids.append(v)
        va, vb = ids
        self._add(va, vb)
        self._add(vb, va)
        self.chords.add(frozenset((va, vb)))
        for v in touched:
            self._turns(v)
        cyc = self.faces.pop(face)
        # only this face changes: its half-edges (split ones by their halves) and the chord's
        starts = [(a, b) for a, b in zip(cyc, cyc[1:] + cyc[:1])] + halves + [(va, vb), (vb, va)]
        self._trace(starts)
        return va, vb


def _signed_area(xy: np.ndarray) -> float:
    c = xy - xy.mean(axis=0)
    return 0.5 * float(np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1]))


def _pinch(cyc: list[int]) -> tuple[int, int, int] | None:
    """(position i, position j, vertex) of the first vertex the cycle visits twice."""
    seen: dict[int, int] = {}
    for j, v in enumerate(cyc):
        if v in seen:
            return seen[v], j, v
        seen[v] = j
    return None


def split(domain, size: float):
    """``(pieces, owner)``: ``domain`` with every region whose boundary passes a point twice cut
    into pieces with simple boundaries, and the original region of each piece.

    ``size`` is the element size (domain units): chords keep `CHORD_CLEARANCE` sizes from the
    touching point where the region allows it. A region without such a point is its own piece.
    """
    pieces: list = []
    owner: list[int] = []
    shared = None
    for r, region in enumerate(domain.regions):
        rings = list(region.rings)
        if not any(m.any() for m in repeated_mask(rings)):
            pieces.append(region)
            owner.append(r)
            continue
        if shared is None:
            shared = edges_in_two_regions(domain)
        for ext, holes in _cut(rings, size, shared):
            pieces.append(type(region)(ext, tuple(holes)))
            owner.append(r)
    return type(domain)(tuple(pieces)), np.array(owner, np.int64)


def _edge_set(rings: list[np.ndarray]) -> set:
    out = set()
    for r in rings:
        k = _keys(r).tolist()
        out.update(frozenset(e) for e in zip(k, k[1:] + k[:1]))
    return out


def edges_in_two_regions(domain) -> set:
    """Undirected edges (pairs of exact coordinates) that appear in two or more regions."""
    if len(domain.regions) < 2:
        return set()
    count: dict = {}
    for region in domain.regions:
        for e in _edge_set(list(region.rings)):
            count[e] = count.get(e, 0) + 1
    return {e for e, c in count.items() if c > 1}


def pieces(rings: list[np.ndarray], size: float, shared: set, inner: list[np.ndarray] = ()):
    """The pieces of one region cut along the ``inner`` polylines (which end on the rings or on
    each other, bitwise; a polyline with a free end leaves a pinch that a chord mends) and
    wherever the boundary passes a point twice: [(exterior, [holes])], simple rings.
    ``shared``: `edges_in_two_regions` of the domain (no chord ends inside those)."""
    return _cut(rings, size, shared, inner)


def _cut(rings: list[np.ndarray], size: float, shared: set, inner: list[np.ndarray] = ()):
    """The pieces of one region: [(exterior, [holes])], simple rings, chords shared exactly."""
    g = _Graph(rings, inner)
    boundary = shapely.multilinestrings(
        [shapely.linestrings(np.vstack([r, r[:1]])) for r in rings])
    region_geom = shapely.make_valid(shapely.Polygon(rings[0], rings[1:]))
    shapely.prepare(region_geom)
    chords: list = [shapely.linestrings(line) for line in inner if len(line) > 1]
    todo = list(g.faces)
    for _ in range(_MAX_CHORDS):
        while todo and (todo[-1] not in g.faces or _pinch(g.faces[todo[-1]]) is None):
            todo.pop()
        if not todo:
            break
        face = todo[-1]
        cyc = g.faces[face]
        i, j, v = _pinch(cyc)
        sub_a = cyc[i:j] + [v]            # from the touching point round to it
        sub_b = cyc[j:] + cyc[:i] + [v]
        ch = _best_chord(g, sub_a, sub_b, v, size, boundary, np.array(chords, dtype=object),
                         region_geom, shared)
        if ch is None:
            raise DomainError(f"the region touching itself near {_fmt(g.xy[v])} cannot be cut "
                              "into simple pieces by a straight chord")
        before = set(g.faces)
        va, vb = g.add_chord(face, ch)
        todo += [f for f in g.faces if f not in before]
        chords.append(shapely.linestrings([g.xy[va], g.xy[vb]]))
    cycles = list(g.faces.values())
    shells = [c for c in cycles if _signed_area(g.xy[c]) > 0]
    holes = [c for c in cycles if _signed_area(g.xy[c]) <= 0]
    shell_polys = [shapely.Polygon(g.xy[c]) for c in shells]
    out = [(g.xy[c], []) for c in shells]
    for h in holes:
        # the smallest face around the whole hole (a ring of touching holes may enclose an
        # island, a face of its own inside the hole's outline; a closed inner curve is the
        # outline of a face and of a hole: not its own)
        hole = shapely.Polygon(g.xy[h])
        around = [k for k, sp in enumerate(shell_polys) if shapely.covers(sp, hole)
                  and set(shells[k]) != set(h)]
        out[min(around, key=lambda k: shell_polys[k].area)][1].append(g.xy[h])
    polys = [shapely.Polygon(e, h) for e, h in out]
    area = sum(_signed_area(r) for r in rings)
    if not all(shapely.is_valid(polys)) or not math.isclose(
            sum(p.area for p in polys), area, rel_tol=1e-9):
        raise MeshingError(f"the pieces of a region touching itself near {_fmt(g.xy[0])} are "
                           "not a partition of it (please report)")
    return out


def _best_chord(g, sub_a, sub_b, v, size, boundary, chords, region_geom, shared):
    """The chord across the touching point ``v``, from the path ``sub_a`` to ``sub_b`` (both
    from ``v`` round to ``v``): ((point, edge), (point, edge)), edge None at a vertex; clear
    of ``v``, about one size long, square to the boundary, inside the region and crossing
    nothing. Failing every such chord, a short one across a wedge at ``v`` (always exists)."""
    options = []
    for src, dst in ((sub_a, sub_b), (sub_b, sub_a)):
        options += _candidates(g, src, dst, v, size, shared)
    options.sort(key=lambda o: o[0])
    chord_tree = shapely.STRtree(chords) if len(chords) else None
    span = max(float(np.ptp(g.xy[:, 0])), float(np.ptp(g.xy[:, 1])))
    tol = 1e-9 * span

    def clear(pa, pb) -> bool:
        if not shapely.contains(region_geom, shapely.points(0.5 * (pa + pb))):
            return False
        seg = shapely.linestrings([pa, pb])
        hits = [shapely.intersection(seg, boundary)]
        if chord_tree is not None:
            hits += [shapely.intersection(seg, chords[k]) for k in chord_tree.query(seg)]
        for hit in hits:
            if shapely.get_dimensions(hit) > 0:
                return False
            for q in shapely.get_coordinates(hit):
                if min(np.hypot(*(q - pa)), np.hypot(*(q - pb))) > tol:
                    return False
        return True

    for _, (pa, ea), (pb, eb) in options[:200]:
        if clear(pa, pb):
            return (pa, ea), (pb, eb)
    # across a wedge at v: from the edge arriving at v on one path to the edge leaving on the
    # other, ever closer to v
    for into, away in ((sub_a[-2], sub_b[1]), (sub_b[-2], sub_a[1])):
        e_in, e_out = (into, v), (v, away)
        if not (g.free(*e_in, shared) and g.free(*e_out, shared)):
            continue
        p, u, w = g.xy[v], g.xy[into] - g.xy[v], g.xy[away] - g.xy[v]
        d = min(size, 0.5 * float(np.hypot(*u)), 0.5 * float(np.hypot(*w)))
        for _ in range(30):
            pa = p + u * (d / np.hypot(*u))
            pb = p + w * (d / np.hypot(*w))
            if clear(pa, pb):
                return (pa, e_in), (pb, e_out)
            d *= 0.5
    return None


def _candidates(g, src, dst, v, size, shared):
    """Chords from points of the path ``src`` to their nearest points on ``dst``, as
    (score, (point, edge), (point, edge)); the score favours chords clear of the touching
    point ``v`` (by `CHORD_CLEARANCE` sizes, else a quarter size), then short ones square to
    the boundary."""
    p = g.xy[v]
    src_xy, dst_xy = g.xy[src], g.xy[dst]
    pts, ends, tangents = [], [], []
    for k in range(len(src) - 1):
        a, b = src_xy[k], src_xy[k + 1]
        if k > 0 and not g.junction(src[k]):
            pts.append(a)
            ends.append(None)
            tangents.append((a - src_xy[k - 1], b - a))
        if g.free(src[k], src[k + 1], shared):
            n = int(min(np.hypot(*(b - a)) / size, 50))
            for t in np.arange(1, n + 1) / (n + 1):
                pts.append(a + t * (b - a))
                ends.append((src[k], src[k + 1]))
                tangents.append((b - a,))
    if not pts:
        return []
    pts = np.array(pts)
    if len(pts) > _MAX_CANDIDATES:
        pick = np.linspace(0, len(pts) - 1, _MAX_CANDIDATES).round().astype(int)
        pts, ends, tangents = pts[pick], [ends[i] for i in pick], [tangents[i] for i in pick]
    out = []
    seg_tree = shapely.STRtree(shapely.linestrings(np.stack([dst_xy[:-1], dst_xy[1:]], axis=1)))
    vertex_tree = shapely.STRtree(shapely.points(dst_xy))
    for level, clear in enumerate((CHORD_CLEARANCE * size, 0.25 * size, 0.0)):
        far = np.flatnonzero(np.hypot(*(pts - p).T) > clear)
        target = shapely.linestrings(dst_xy)
        if clear > 0:
            target = shapely.difference(target, shapely.buffer(shapely.points(p), clear))
        if shapely.is_empty(target) or not len(far):
            continue
        lines = shapely.shortest_line(shapely.points(pts[far]), target)
        near = shapely.get_coordinates(lines).reshape(-1, 2, 2)[:, 1]
        for i, end in zip(far.tolist(), _on_path(g, near, dst, dst_xy, shared, size, seg_tree,
                                                 vertex_tree)):
            if end is None:
                continue
            b, e_b, tan_b = end
            d = b - pts[i]
            length = float(np.hypot(*d))
            if length == 0:
                continue
            sq = _squareness(tangents[i], d) * _squareness(tan_b, -d)
            # a chord closer to the touching point ranks after every clearer one; then one
            # element across (length ~ size: a much shorter chord forces small elements)
            cost = (length / size + size / length) / max(sq, 0.05)
            out.append(((level, cost), (pts[i], ends[i]), (b, e_b)))
    return out


def _on_path(g, near, path, path_xy, shared, size, seg_tree, vertex_tree):
    """Per chord end in ``near`` on ``path``: (point, edge or None, tangents), snapped to a
    vertex within 0.1 size (or when its edge may not be split); None if that vertex is a
    junction."""
    pts = shapely.points(near)
    (i_e, e_idx) = seg_tree.query_nearest(pts, all_matches=False)
    (i_v, k_idx), dist = vertex_tree.query_nearest(pts, all_matches=False, return_distance=True)
    edge = np.empty(len(near), np.int64)
    edge[i_e] = e_idx
    vert = np.empty(len(near), np.int64)
    vert[i_v] = k_idx
    dv = np.empty(len(near))
    dv[i_v] = dist
    a, c = path_xy[edge], path_xy[edge + 1]
    ab = c - a
    t = ((near - a) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-300)
    out = []
    for n in range(len(near)):
        e, k = int(edge[n]), int(vert[n])
        if dv[n] > 0.1 * size and 0 < t[n] < 1 and g.free(path[e], path[e + 1], shared):
            out.append((near[n], (path[e], path[e + 1]), (ab[n],)))
        elif g.junction(path[k]) or k in (0, len(path) - 1):
            out.append(None)
        else:
            out.append((path_xy[k].copy(), None,
                        (path_xy[k] - path_xy[k - 1], path_xy[k + 1] - path_xy[k])))
    return out


def _squareness(tangents, d) -> float:
    """How square the chord leaving the boundary in direction ``d`` (into the region) meets
    it: the smaller of the two angles it makes with the boundary there, over 90 degrees,
    capped at 1. ``tangents``: the edge's direction, or the directions of the edges into and
    out of the vertex (region on the left)."""
    out_ray = tangents[-1]
    in_ray = -tangents[0]
    a_d = math.atan2(d[1], d[0])
    first = (a_d - math.atan2(out_ray[1], out_ray[0])) % (2 * math.pi)
    second = (math.atan2(in_ray[1], in_ray[0]) - a_d) % (2 * math.pi)
    return min(first, second, 0.5 * math.pi) / (0.5 * math.pi)


def chord_edges(loops: list[list[np.ndarray]], owner: np.ndarray) -> set[tuple[int, int]]:
    """Seed edges ``(min id, max id)`` that two pieces of one region share (on their chords)."""
    seen: dict[tuple[int, int], int] = {}
    out = set()
    for piece, rings in enumerate(loops):
        for lp in rings:
            for a, b in zip(lp.tolist(), np.roll(lp, -1).tolist()):
                e = (min(a, b), max(a, b))
                if e in seen and owner[seen[e]] == owner[piece] and seen[e] != piece:
                    out.add(e)
                seen.setdefault(e, piece)
    return out


def boundary_tags(tags: dict, loops: list[list[np.ndarray]], points: np.ndarray, domain,
                  owner: np.ndarray) -> dict:
    """The seeds' edge tags with the boundary edges of cut regions tagged by the user's rings:
    a piece's exterior runs along the region's holes too, and those edges stay "hole"."""
    cut = np.flatnonzero(np.bincount(owner) > 1)
    if not len(cut):
        return tags
    lines, is_hole = [], []
    for r in cut.tolist():
        for k, ring in enumerate(domain.regions[r].rings):
            lines.append(shapely.linestrings(np.vstack([ring, ring[:1]])))
            is_hole.append(k > 0)
    edges = sorted({(min(a, b), max(a, b)) for piece in np.flatnonzero(np.isin(owner, cut))
                    for lp in loops[piece] for a, b in zip(lp.tolist(), np.roll(lp, -1).tolist())
                    if tags.get((min(a, b), max(a, b))) in ("outer", "hole")})
    if not edges:
        return tags
    e = np.array(edges)
    mid = shapely.points(0.5 * (points[e[:, 0]] + points[e[:, 1]]))
    i, k = shapely.STRtree(lines).query_nearest(mid, all_matches=False)
    out = dict(tags)
    for n, ring in zip(i.tolist(), k.tolist()):
        out[edges[n]] = "hole" if is_hole[ring] else "outer"
    return out
