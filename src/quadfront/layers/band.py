"""Room for the layers: a band of one quad row along a closed boundary loop whose first row of
quads is too thin for the whole stack (small curvature-refined holes, many layers).

`make_room` (called by `add_layers_to_mesh` before the split) replaces the quads near such a
loop by a band of one quad per boundary edge, thick enough for the stack, and the advancing
front meshes the annulus between the band and the rest of the mesh; the boundary keeps its
seeds. A loop where that cannot be done validly and about as well keeps its quads (a note says
why).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import polygon_area
from ..topology import boundary_edges as mesh_boundary_edges
from ..topology import unique_edges
from .common import fmt_xy, min_sj
from .rays import ROOM_FRACTION

#: A closed layered loop gets a band when one of its vertices' shortest interior edge is below
#: this many times the stack's height over `ROOM_FRACTION`; the band is that thick.
BAND_MARGIN = 1.15
# quads this close to the band (x its thickness) are re-meshed too; tried in turn until the
# re-meshed quads are about as good as the quads they replace
_BAND_CLEARANCE = (0.35, 0.8, 1.5)
_BAND_QUALITY = 0.2         # ... their worst scaled Jacobian at least this (or the old worst)
_BAND_MIN_SJ = 0.05         # every band quad at least this square in its worst corner
_BAND_SMOOTH = 60           # sweeps that straighten the band's directions along the loop
_BAND_MIN_DOT = 0.35        # a band direction stays this far inside both boundary edges' normals


@dataclass
class RoomResult:
    """`make_room`'s mesh, how many loops got a band and, per loop that needed one and did not
    get it, why."""

    points: np.ndarray
    quads: np.ndarray
    region: np.ndarray
    banded: int
    notes: list[str]
    new_id: np.ndarray | None = None
    """Old vertex id -> new (vertices no quad uses any more are dropped), or None."""


def make_room(
    points: np.ndarray,
    quads: np.ndarray,
    region: np.ndarray,
    boundary_edges: np.ndarray,
    stack: float,
) -> RoomResult:
    """Leave room for a layer stack of height ``stack`` along the closed loops of
    ``boundary_edges`` whose first row of quads is too thin for it.

    Around such a loop, the quads near it are removed and replaced by a band of one quad per
    boundary edge, ``BAND_MARGIN * stack / ROOM_FRACTION`` thick, and the advancing front
    meshes what lies between the band and the rest of the mesh. The boundary itself is
    untouched (same vertices, same edges), so its seeds keep their curvature. A loop where
    that fails (the band would reach another boundary, cross itself, or the re-meshing fails
    or is not valid) keeps its quads; ``notes`` says where.
    """
    pts = np.asarray(points, dtype=np.float64)
    qs = np.asarray(quads, dtype=np.int64)
    reg = np.asarray(region)
    notes: list[str] = []
    if stack <= 0 or len(qs) == 0:
        return RoomResult(pts, qs, reg, 0, notes)
    need = stack / ROOM_FRACTION
    short = _shortest_interior_edge(pts, qs)
    banded = 0
    for loop in _closed_loops(qs, boundary_edges):
        if short[loop].min() * BAND_MARGIN >= need:
            continue
        out = None
        for clearance in _BAND_CLEARANCE:
            try:
                out = _band(pts, qs, reg, loop, BAND_MARGIN * need, clearance)
                break
            except _NoBand as err:
                why = err
                if err.final:
                    break
        if out is None:
            notes.append(f"no room made for the layers along the loop through "
                         f"{fmt_xy(pts[loop[0]])}: {why}")
            continue
        pts, qs, reg = out
        banded += 1
    new_id = None
    if banded:
        used = np.zeros(len(pts), dtype=bool)
        used[qs.ravel()] = True
        if not used.all():
            new_id = np.cumsum(used) - 1
            pts, qs = pts[used], new_id[qs]
    return RoomResult(pts, qs, reg, banded, notes, new_id)


def _closed_loops(qs: np.ndarray, boundary_edges: np.ndarray) -> list[list[int]]:
    """The closed loops (of three edges or more) the mesh boundary edges among
    ``boundary_edges`` form, each in the orientation of its quads, from its lowest vertex."""
    on_boundary = set(map(tuple, mesh_boundary_edges(qs).tolist()))   # as in their quads
    nxt: dict[int, int] = {}
    for a, b in np.asarray(boundary_edges, dtype=np.int64).reshape(-1, 2).tolist():
        if (a, b) not in on_boundary:
            a, b = b, a
        if (a, b) in on_boundary:
            nxt[a] = b
    loops, seen = [], set()
    for v0 in sorted(nxt):
        if v0 in seen:
            continue
        loop, v = [], v0
        while v in nxt and v not in seen:
            seen.add(v)
            loop.append(v)
            v = nxt[v]
        if v == v0 and len(loop) >= 3:
            loops.append(loop)
    return loops


class _NoBand(Exception):
    """Why a loop cannot get a band; ``final`` when a wider re-meshed area cannot help."""

    def __init__(self, why: str, final: bool = False) -> None:
        super().__init__(why)
        self.final = final


def _shortest_interior_edge(pts: np.ndarray, qs: np.ndarray) -> np.ndarray:
    """Per vertex, the shortest mesh edge at it that is not on the boundary (inf if none)."""
    n = len(pts)
    edges, cnt = unique_edges(qs, n)
    u, w = edges[:, 0], edges[:, 1]
    inner = cnt == 2
    ln = np.hypot(*(pts[u[inner]] - pts[w[inner]]).T)
    out = np.full(n, np.inf)
    np.minimum.at(out, u[inner], ln)
    np.minimum.at(out, w[inner], ln)
    return out


def _band_directions(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions into the domain at each vertex of loop ``P`` (domain on the left),
    smoothed along the loop so that neighbouring rays do not cross, and the factor by which a
    ray is longer than its height above the boundary."""
    e_out = np.roll(P, -1, axis=0) - P
    e_in = P - np.roll(P, 1, axis=0)
    n_out = np.stack([-e_out[:, 1], e_out[:, 0]], axis=1)
    n_in = np.stack([-e_in[:, 1], e_in[:, 0]], axis=1)
    n_out /= np.linalg.norm(n_out, axis=1)[:, None]
    n_in /= np.linalg.norm(n_in, axis=1)[:, None]
    bis = n_out + n_in
    ln = np.linalg.norm(bis, axis=1)
    flat = ln < 1e-9                                  # a spike: the edge direction reversed
    bis[flat] = _unit_rows(e_in[flat])
    bis[~flat] /= ln[~flat, None]
    d = bis.copy()
    for _ in range(_BAND_SMOOTH):
        s = np.roll(d, 1, axis=0) + 2.0 * d + np.roll(d, -1, axis=0)
        s = _unit_rows(s)
        ok = (np.einsum("ij,ij->i", s, n_in) > _BAND_MIN_DOT) & \
             (np.einsum("ij,ij->i", s, n_out) > _BAND_MIN_DOT)
        d[ok] = s[ok]
    # the height above the boundary of a point at distance 1 along d: the smaller of the two
    # edges' normal components
    h = np.minimum(np.einsum("ij,ij->i", d, n_in), np.einsum("ij,ij->i", d, n_out))
    return d, 1.0 / np.clip(h, _BAND_MIN_DOT, 1.0)


def _unit_rows(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=1), 1e-300)[:, None]


def _band(pts: np.ndarray, qs: np.ndarray, reg: np.ndarray, loop: list[int], thick: float,
          clearance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mesh with a band of ``thick`` along ``loop`` and the quads within ``clearance *
    thick`` of it re-meshed; raises `_NoBand`."""
    import shapely

    m = len(loop)
    L = np.array(loop, dtype=np.int64)
    P = pts[L]
    d, stretch = _band_directions(P)
    far = P + (thick * np.minimum(stretch, 3.0))[:, None] * d
    n0 = len(pts)
    o_ids = n0 + np.arange(m)
    band = np.stack([L, np.roll(L, -1), np.roll(o_ids, -1), o_ids], axis=1)
    allp = np.vstack([pts, far])
    if min_sj(allp[band]).min() < _BAND_MIN_SJ:
        raise _NoBand("the band's rays would cross (the boundary curves too sharply inward)",
                      final=True)
    ring = shapely.LinearRing(far)
    if not ring.is_simple:
        raise _NoBand("the band's far side would cross itself", final=True)
    band_poly = shapely.union_all([shapely.Polygon(allp[b]) for b in band.tolist()])
    reach = band_poly.buffer(clearance * thick)
    polys = shapely.polygons(pts[qs])
    tree = shapely.STRtree(polys)
    hit = np.zeros(len(qs), dtype=bool)
    hit[tree.query(reach, predicate="intersects")] = True
    # every quad at a loop vertex goes too, and whatever the removed quads enclose
    hit |= np.isin(qs, L).any(axis=1)
    cavity_edges, removed = _cavity(pts, qs, hit, set(zip(loop, loop[1:] + loop[:1])))
    if len(set(reg[removed].tolist())) > 1:
        raise _NoBand("the band would reach another region", final=True)
    outer = _single_loop(cavity_edges)
    if outer is None:
        raise _NoBand("the quads to re-mesh around the band do not form one ring")
    outer_poly = shapely.Polygon(pts[outer])
    if not outer_poly.is_valid or not outer_poly.exterior.is_ccw:
        raise _NoBand("the quads around the band do not enclose it")
    if not outer_poly.buffer(-0.1 * clearance * thick).contains(ring):
        raise _NoBand("the band would come too close to the rest of the mesh")
    # the annulus between the band and the kept quads, meshed by the advancing front
    loc = np.concatenate([outer, o_ids])
    lp_outer = np.arange(len(outer))
    lp_band = len(outer) + np.arange(m)
    try:
        new_xy, fill_local = _mesh_annulus(allp[loc], [lp_outer, lp_band])
    except Exception as err:  # noqa: BLE001 - any engine failure keeps the original quads
        raise _NoBand(f"the advancing front could not mesh around the band ({err})") from None
    new_xy = np.asarray(new_xy, dtype=np.float64).reshape(-1, 2)
    if not len(fill_local):
        raise _NoBand("the advancing front could not mesh around the band")
    gid = np.concatenate([loc, n0 + m + np.arange(len(new_xy))])
    fill = gid[np.asarray(fill_local, dtype=np.int64)]
    out_pts = np.vstack([allp, new_xy])
    keep = np.flatnonzero(~removed)
    out_q = np.vstack([qs[keep], band, fill])
    r0 = reg[removed][0]
    out_r = np.concatenate([reg[keep], np.full(len(band) + len(fill), r0, dtype=reg.dtype)])
    from ..optimize import optimize_worst
    from ..smoothing import smooth

    fixed = np.ones(len(out_pts), dtype=bool)
    fixed[n0 + m:] = False
    out_pts = smooth(out_pts, out_q, fixed)
    out_pts, _ = optimize_worst(out_pts, out_q, fixed)   # the worst re-meshed quads, max-min
    new = np.vstack([band, fill])
    worst = float(min_sj(out_pts[new]).min())
    if worst < min(_BAND_QUALITY, float(min_sj(pts[qs[removed]]).min())):
        raise _NoBand(f"the quads re-meshed around the band would be poor (worst scaled "
                      f"Jacobian {worst:.2g})")
    area_old = _area_sum(pts[qs[removed]])
    area_new = _area_sum(out_pts[new])
    if not abs(area_new - area_old) <= 1e-9 * max(abs(area_old), 1e-300) + 1e-12:
        raise _NoBand("the quads around the band would not cover the removed ones exactly")
    return out_pts, out_q, out_r


def _area_sum(quads_xy: np.ndarray) -> float:
    """Total signed area of quads given as ``(m, 4, 2)`` corners."""
    return float(np.sum([polygon_area(q) for q in quads_xy]))


def _cavity(pts: np.ndarray, qs: np.ndarray, hit: np.ndarray,
            loop_e: set[tuple[int, int]]) -> tuple[list[tuple[int, int]], np.ndarray]:
    """The directed boundary (removed quads on the left) of the removed quads, less the loop's
    own edges, after adding the kept quads the removed ones enclose; and the removed mask."""
    removed = hit.copy()
    for _ in range(50):
        cnt: set[tuple[int, int]] = set()
        for q in qs[removed].tolist():
            cnt.update(zip(q, q[1:] + q[:1]))
        edges = [e for e in cnt if (e[1], e[0]) not in cnt and e not in loop_e]
        loops = _loops_of(edges)
        if loops is None or len(loops) <= 1:
            return edges, removed
        # several loops: all but the outermost bound kept patches inside; remove those too
        areas = [abs(polygon_area(pts[np.array(lp)])) for lp in loops]
        big = int(np.argmax(areas))
        inner = np.zeros(len(pts), dtype=bool)
        for k, lp in enumerate(loops):
            if k != big:
                inner[lp] = True
        add = ~removed & inner[qs].any(axis=1)
        if not add.any():
            return edges, removed
        removed |= add
    return edges, removed


def _loops_of(edges: list[tuple[int, int]]) -> list[list[int]] | None:
    out: dict[int, int] = {}
    for a, b in edges:
        if a in out:
            return None
        out[a] = b
    loops, seen = [], set()
    for v0 in out:
        if v0 in seen:
            continue
        lp, v = [], v0
        while v not in seen:
            if v not in out:
                return None
            seen.add(v)
            lp.append(v)
            v = out[v]
        if v != v0:
            return None
        loops.append(lp)
    return loops


def _single_loop(edges: list[tuple[int, int]]) -> np.ndarray | None:
    loops = _loops_of(edges)
    if loops is None or len(loops) != 1 or len(loops[0]) % 2:
        return None
    return np.array(loops[0], dtype=np.int64)


def _mesh_annulus(xy: np.ndarray, loops: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The advancing front (``policy.REPATCH_POLICY``) on the annulus between a band and the
    rest of the mesh: ``loops`` (the outer CCW, the band's CW) are ids into ``xy`` covering all of it;
    returns the new points and the quads on ids into ``xy`` followed by them.

    Loops the front leaves open are closed as `meshing.mesh` closes them on a region with
    shared curves: the loop closures, else the whole annulus split into quads by
    `engine.splits.region_split`; `MeshingError` when neither works.
    """
    from ..engine.advance import advance
    from ..engine.closure import close_remaining
    from ..engine.splits import region_split
    from ..errors import MeshingError
    from ..policy import REPATCH_POLICY, get

    repatch = get(REPATCH_POLICY).bind()

    lo, hi = xy.min(axis=0), xy.max(axis=0)
    center, scale = 0.5 * (lo + hi), float(max(hi - lo))
    P = (xy - center) / scale                   # the engine's frame: about 1 across
    sizes = np.zeros(len(P))
    for lp in loops:
        e = np.linalg.norm(np.roll(P[lp], -1, axis=0) - P[lp], axis=1)
        sizes[lp] = 0.5 * (e + np.roll(e, 1))
    size = float(sizes.max())
    area = sum(polygon_area(P[lp]) for lp in loops)
    med = float(np.median(sizes))
    expected = int(abs(area) / max(med, 1e-12) ** 2 * 1.5) + len(P)
    boundary = np.ones(len(P), np.int64)
    res = advance(P, loops, boundary, expected_quads=expected, cell=2.0 * med,
                  seed_size=sizes, max_size=size, policy=repatch)
    points, quads = res.points, res.quads
    if res.remaining:
        bnd = np.concatenate([boundary, np.zeros(len(points) - len(P), np.int64)])
        try:
            points, quads, _ = close_remaining(points, quads, res.remaining, bnd, size, {},
                                               policy=repatch)
        except MeshingError:
            whole = region_split(P, loops)
            if whole is None:
                raise
            points = np.vstack([P, whole[0]])
            quads = whole[1]
    return points[len(P):] * scale + center, quads
