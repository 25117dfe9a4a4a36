"""Mesh validity: the DESIGN.md invariants, checked and explained with coordinates.

`check` returns human reasons (empty = valid); `is_valid` and `assert_valid` wrap it. Geometry
is tested in a frame centred on the bounding box (of the mesh and the domain) and scaled by its
diagonal, so every tolerance is relative: a mesh 1e-6 across or offset by 1e7 validates the same
as a unit one (up to the precision its coordinates carry).
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

from ._boxes import box_pairs as _box_pairs, chunks as _chunks, quad_boxes as _quad_boxes
from .errors import MeshingError
from .fidelity import DEFAULT_TOLERANCE, Tolerance, domain_segments, hausdorff
from .geometry import cell_areas, polygon_area
from . import quality as _quality
from .quality import _min4
from .quality import corner_sj as _corner_sj_chunked
from .topology import edge_keys

__all__ = ["AREA_RTOL", "CORNER_TURN_DEG", "DEFAULT_TOL", "assert_valid", "boundary_distance",
           "check", "is_valid"]

#: Relative tolerance: minimum scaled Jacobian of a corner, and distances as a fraction of the
#: bounding-box diagonal.
DEFAULT_TOL = 1e-9
#: Relative tolerance between the mesh area and the domain area.
AREA_RTOL = 1e-6
#: A domain vertex where the boundary turns by more than this (degrees) must be a mesh vertex.
CORNER_TURN_DEG = 30.0
#: Examples listed per kind of failure before "and N more".
_EXAMPLES = 5


def check(
    points: np.ndarray,
    quads: np.ndarray,
    domain: Any = None,
    *,
    corners: np.ndarray | None = None,
    tol: float | None = None,
    area_rtol: float = AREA_RTOL,
    boundary_tolerance: Any = None,
    min_size: float = 0.0,
    constraints: Any = None,
) -> list[str]:
    """Why the mesh breaks the invariants, one human line per problem; empty when valid.

    Checks: cells are quads of 4 distinct in-range vertex ids; every quad strictly convex and
    counter-clockwise (every corner's scaled Jacobian > ``tol``); conformity (an edge is used by
    at most 2 quads, in opposite directions; no hanging, coincident or unused vertices); no
    overlap (no vertex inside another quad, no two edges crossing). With ``domain`` (a
    `quadfront.domain.Domain`, a shapely polygon, or anything `quadfront.domain.load` reads):
    every mesh boundary vertex lies on the domain boundary (shared curves between regions are
    interior).
    ``corners`` ``(k, 2)`` must be mesh vertices; by default, with a domain and the default
    boundary tolerance, every domain vertex where the boundary turns by more than
    `CORNER_TURN_DEG` degrees (a tolerance of the user's own lets a noisy trace's zigzags go).

    Boundary fidelity (``quadfront.fidelity``): the Hausdorff distance between the mesh
    boundary and the domain boundary stays within ``boundary_tolerance`` (default ``"0.05h"``:
    0.05 times the local element size, the longest mesh boundary edge at the place but at least
    ``min_size``; a number: domain units), measured on both boundaries densified; the area then agrees within
    ``area_rtol`` plus the band that distance allows along the boundary. `boundary_distance`
    gives the distance itself. Embedded ``constraints`` (default: the Domain's own) conform:
    each point a mesh vertex, each segment a chain of mesh edges (``quadfront.embed.reasons``).
    """
    tol = DEFAULT_TOL if tol is None else float(tol)
    pts, qs, reasons = _structure(points, quads)
    if reasons:
        return reasons
    regions = _regions(domain) if domain is not None else None
    used = np.bincount(qs.ravel(), minlength=len(pts)) > 0
    frame = _Frame.fit(pts[used], regions, tol)
    p = frame.to_local(pts)

    corner_sj = _corner_sj_chunked(p, qs)          # (4, m)
    area = np.concatenate([cell_areas(p, qs[s]) for s in _chunks(len(qs), _quality.QUAD_CHUNK)])
    good = (area > 0) & (_min4(corner_sj) > tol)
    reasons += _orientation(pts, qs, corner_sj, area, good)
    del corner_sj

    keys, a, b = edge_keys(qs, len(p))
    fwd = a < b
    del a, b
    edges, counts, forward = _edge_table(keys, fwd, len(p))
    del fwd
    reasons += _conformity(pts, qs, keys, edges, counts, forward)
    del keys, forward
    reasons += _capped(
        (f"vertex {v} at {_xy(pts[v])} is used by no quad" for v in np.flatnonzero(~used)),
        int((~used).sum()), "unused vertices",
    )
    reasons += _vertices_against_quads(pts, p, qs, used, good, frame.eps)
    reasons += _crossings(pts, p, edges, frame.eps)

    what = "corner"
    if regions is not None:
        local_regions = [(frame.to_local(ext), [frame.to_local(h) for h in holes])
                         for ext, holes in regions]
        bedges = edges[counts == 1]
        fid, band = _fidelity(pts, p, bedges, local_regions, frame,
                              Tolerance.parse(boundary_tolerance), min_size)
        reasons += _area(area, local_regions, frame, area_rtol, band)
        reasons += _on_domain_boundary(pts, p, bedges, local_regions, frame) + fid
        if corners is None and str(Tolerance.parse(boundary_tolerance)) == DEFAULT_TOLERANCE:
            corners = np.concatenate([_turning_vertices(r) for ext, holes in regions
                                      for r in (ext, *holes)])
            what = "domain corner"
    if corners is not None:
        reasons += _corners_kept(np.asarray(corners, dtype=np.float64).reshape(-1, 2),
                                 frame, p, used, what)
    constraints = getattr(domain, "constraints", ()) if constraints is None else constraints
    if len(constraints):
        from .embed import reasons as not_conforming

        reasons += not_conforming(pts, qs, constraints)
    return reasons


def is_valid(points: np.ndarray, quads: np.ndarray, domain: Any = None, **kwargs: Any) -> bool:
    """True when `check` finds nothing wrong."""
    return not check(points, quads, domain, **kwargs)


def assert_valid(
    points: np.ndarray, quads: np.ndarray, domain: Any = None, *, limit: int = 3, **kwargs: Any
) -> None:
    """Raise `MeshingError` naming the first ``limit`` reasons when the mesh is invalid."""
    reasons = check(points, quads, domain, **kwargs)
    if reasons:
        more = f" (and {len(reasons) - limit} more)" if len(reasons) > limit else ""
        raise MeshingError("invalid mesh: " + "; ".join(reasons[:limit]) + more)


# ---------------------------------------------------------------------------------------------
# frame, domain access, formatting
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Frame:
    """Local coordinates ``(p - center) / scale``; ``eps`` is the distance tolerance in them."""

    center: np.ndarray
    scale: float
    eps: float

    @classmethod
    def fit(cls, pts: np.ndarray, regions: list | None, tol: float) -> _Frame:
        clouds = [pts]
        if regions:
            clouds += [r for ext, holes in regions for r in (ext, *holes)]
        cloud = np.concatenate([c for c in clouds if len(c)] or [np.zeros((1, 2))])
        lo, hi = cloud.min(axis=0), cloud.max(axis=0)
        scale = float(np.hypot(*(hi - lo))) or 1.0
        # coordinates carry half an ulp of their magnitude: do not ask for more than that
        rounding = 4.0 * np.finfo(np.float64).eps * float(np.abs(cloud).max()) / scale
        return cls(center=(lo + hi) / 2.0, scale=scale, eps=max(tol, rounding))

    def to_local(self, xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy, dtype=np.float64) - self.center) / self.scale


def _regions(domain: Any) -> list[tuple[np.ndarray, list[np.ndarray]]]:
    """(exterior, holes) rings as float arrays, from a Domain, a shapely polygon or a source."""
    if not hasattr(domain, "regions"):
        if isinstance(domain, shapely.Geometry):
            polys = shapely.get_parts(domain)
            return [(np.asarray(pg.exterior.coords)[:-1],
                     [np.asarray(h.coords)[:-1] for h in pg.interiors])
                    for pg in polys if isinstance(pg, shapely.Polygon)]
        from .domain import load

        domain = load(domain)
    return [(np.asarray(r.exterior, dtype=np.float64).reshape(-1, 2),
             [np.asarray(h, dtype=np.float64).reshape(-1, 2) for h in r.holes])
            for r in domain.regions]


def _xy(p: np.ndarray) -> str:
    return f"({p[0]:.10g}, {p[1]:.10g})"


def _capped(lines: Iterable[str], total: int, what: str) -> list[str]:
    out = []
    for line in lines:
        if len(out) == _EXAMPLES:
            break
        out.append(line)
    if total > len(out):
        out.append(f"and {total - len(out)} more {what}")
    return out


# ---------------------------------------------------------------------------------------------
# the checks
# ---------------------------------------------------------------------------------------------


def _structure(points: Any, quads: Any) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Shapes, dtypes, finiteness, ids in range and distinct within each quad."""
    pts = np.asarray(points)
    qs = np.asarray(quads)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.issubdtype(pts.dtype, np.number):
        return pts, qs, [f"points must be an (n, 2) array of numbers, got shape {pts.shape}"]
    pts = pts.astype(np.float64, copy=False)
    bad = np.flatnonzero(~np.isfinite(pts).all(axis=1))
    if bad.size:
        return pts, qs, [f"point {bad[0]} is not finite: {_xy(pts[bad[0]])}"
                         + (f" (and {bad.size - 1} more)" if bad.size > 1 else "")]
    if qs.ndim != 2 or qs.shape[1] != 4:
        return pts, qs, [f"cells must be quads: expected an (m, 4) array, got shape {qs.shape}"]
    if qs.size and not np.issubdtype(qs.dtype, np.integer):
        return pts, qs, [f"quads must hold integer vertex ids, got dtype {qs.dtype}"]
    if len(qs) == 0:
        return pts, qs, ["the mesh has no quads"]
    qs = qs.astype(np.int64, copy=False)   # read only below
    reasons: list[str] = []
    out = np.flatnonzero(((qs < 0) | (qs >= len(pts))).any(axis=1))
    reasons += _capped(
        (f"quad {q} refers to vertex {qs[q][(qs[q] < 0) | (qs[q] >= len(pts))][0]}, "
         f"but there are {len(pts)} points" for q in out), out.size, "quads with bad ids",
    )
    s = np.sort(qs, axis=1)
    rep = np.flatnonzero((s[:, 1:] == s[:, :-1]).any(axis=1))
    reasons += _capped(
        (f"quad {q} repeats vertex {s[q][1:][s[q][1:] == s[q][:-1]][0]}" for q in rep),
        rep.size, "quads with a repeated vertex",
    )
    return pts, qs, reasons


def _orientation(pts: np.ndarray, qs: np.ndarray, corner_sj: np.ndarray, area: np.ndarray,
                 good: np.ndarray) -> list[str]:
    """Strictly convex and counter-clockwise: every corner's scaled Jacobian above tol."""
    cw = np.flatnonzero(area <= 0)
    reasons = _capped(
        (f"quad {q} is clockwise (or degenerate) near {_xy(pts[qs[q]].mean(axis=0))}"
         for q in cw), cw.size, "clockwise quads",
    )
    nonconvex = np.flatnonzero(~good & (area > 0))
    worst = corner_sj.argmin(axis=0)

    def line(q: int) -> str:
        k = worst[q]
        return (f"quad {q} is not convex at {_xy(pts[qs[q, k]])} "
                f"(scaled Jacobian {corner_sj[k, q]:.3g})")

    return reasons + _capped((line(q) for q in nonconvex), nonconvex.size, "non-convex quads")


def _edge_table(keys: np.ndarray, fwd: np.ndarray, n: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distinct edges ``(e, 2)``, their use counts, and how many uses run low id -> high id."""
    k2 = keys * 2
    k2 += fwd
    k2.sort(kind="stable")
    low = (k2 & 1).astype(np.int8)
    k2 >>= 1                                         # the keys, sorted
    starts = np.flatnonzero(np.concatenate(([True], k2[1:] != k2[:-1])))
    counts = np.diff(np.append(starts, k2.size))
    forward = np.add.reduceat(low, starts, dtype=np.int64)
    uniq = k2[starts]
    return np.stack([uniq // n, uniq % n], axis=1), counts, forward


def _conformity(pts: np.ndarray, qs: np.ndarray, keys: np.ndarray, edges: np.ndarray,
                counts: np.ndarray, forward: np.ndarray) -> list[str]:
    """Each edge used once (boundary) or twice in opposite directions (interior)."""
    n = len(pts)

    def users(e: int) -> str:
        key = edges[e, 0] * n + edges[e, 1]
        return " and ".join(str(q) for q in np.flatnonzero(keys == key) // 4)

    def seg(e: int) -> str:
        a, b = edges[e]
        return f"edge {a}-{b} from {_xy(pts[a])} to {_xy(pts[b])}"

    many = np.flatnonzero(counts > 2)
    same = np.flatnonzero((counts == 2) & (forward != 1))
    return _capped(
        (f"{seg(e)} is used by {counts[e]} quads ({users(e)})" for e in many),
        many.size, "edges used by more than two quads",
    ) + _capped(
        (f"{seg(e)} runs the same way in quads {users(e)} (one is flipped or they overlap)"
         for e in same), same.size, "edges shared in the same direction",
    )


def _vertices_against_quads(pts: np.ndarray, p: np.ndarray, qs: np.ndarray, used: np.ndarray,
                            good: np.ndarray, eps: float) -> list[str]:
    """No used vertex inside, on an edge of (hanging) or on a corner of (coincident) a quad
    it does not belong to."""
    gq = np.flatnonzero(good)
    vid = np.flatnonzero(used)

    def test(vi: np.ndarray, qi: np.ndarray) -> tuple:
        """A chunk of the candidate pairs: those coincident, hanging, inside."""
        vi, qi = vid[vi], gq[qi]
        own = (qs[qi] == vi[:, None]).any(axis=1)
        v, q = vi[~own], qi[~own]
        c = p[qs[q]]                                     # (k, 4, 2)
        e = c[:, [1, 2, 3, 0]] - c
        r = p[v][:, None, :] - c
        length = np.hypot(e[..., 0], e[..., 1])
        dist = (e[..., 0] * r[..., 1] - e[..., 1] * r[..., 0]) / length   # > 0: left of it
        dmin = dist.min(axis=1)
        inside = dmin > eps
        touch = (dmin >= -eps) & ~inside
        corner_d = np.hypot(r[..., 0], r[..., 1])
        at_corner = touch & (corner_d.min(axis=1) <= eps)
        hanging = touch & ~at_corner
        return (v[at_corner], qs[q[at_corner], corner_d[at_corner].argmin(axis=1)],
                v[hanging], q[hanging], dist[hanging].argmin(axis=1), v[inside], q[inside])

    pv = p if vid.size == len(p) else p[vid]                 # (no copies of all of them)
    found = _box_pairs(pv, pv, *_quad_boxes(p, qs if gq.size == len(qs) else qs[gq], eps),
                       each=test)
    if not found:
        return []
    vc, twin, vh, qh, kh, vin, qin = (np.concatenate(x) for x in zip(*found))
    reasons: list[str] = []
    pairs = np.unique(np.sort(np.stack([vc, twin], axis=1), axis=1), axis=0)
    reasons += _capped(
        (f"vertex {v} at {_xy(pts[v])} coincides with vertex {w}" for v, w in pairs),
        len(pairs), "coincident vertex pairs",
    )
    hv, first = np.unique(vh, return_index=True)
    hq = qh[first]
    hk = kh[first]
    reasons += _capped(
        (f"vertex {v} at {_xy(pts[v])} hangs on edge {qs[q, k]}-{qs[q, (k + 1) % 4]} of quad "
         f"{q} (non-conformal)" for v, q, k in zip(hv, hq, hk)),
        hv.size, "hanging vertices",
    )
    iv, first = np.unique(vin, return_index=True)
    iq = qin[first]
    reasons += _capped(
        (f"vertex {v} at {_xy(pts[v])} lies inside quad {q} (quads overlap)"
         for v, q in zip(iv, iq)),
        iv.size, "vertices inside other quads",
    )
    return reasons


def _crossings(pts: np.ndarray, p: np.ndarray, edges: np.ndarray, eps: float) -> list[str]:
    """No two edges cross properly (touching is the hanging-vertex check's business)."""
    lo, hi = p[edges[:, 0]], p[edges[:, 1]]         # the edges' boxes (no (e, 2, 2) copy)
    lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)

    def side(o: np.ndarray, u: np.ndarray, x: np.ndarray) -> np.ndarray:
        du = u - o
        dx = x - o
        return (du[:, 0] * dx[:, 1] - du[:, 1] * dx[:, 0]) / np.hypot(du[:, 0], du[:, 1])

    def test(i: np.ndarray, j: np.ndarray) -> tuple:
        """A chunk of the candidate pairs: those that cross properly, with s3, s4."""
        keep = (edges[i, 0] != edges[j, 0]) & (edges[i, 0] != edges[j, 1]) \
            & (edges[i, 1] != edges[j, 0]) & (edges[i, 1] != edges[j, 1])
        i, j = i[keep], j[keep]
        a, b = p[edges[i, 0]], p[edges[i, 1]]
        c, d = p[edges[j, 0]], p[edges[j, 1]]
        s1, s2, s3, s4 = side(a, b, c), side(a, b, d), side(c, d, a), side(c, d, b)
        proper = (s1 * s2 < 0) & (s3 * s4 < 0) & (np.minimum(
            np.minimum(np.abs(s1), np.abs(s2)), np.minimum(np.abs(s3), np.abs(s4))) > eps)
        return i[proper], j[proper], s3[proper], s4[proper]

    found = _box_pairs(lo, hi, each=test)
    if not found:
        return []
    hi, hj, s3, s4 = (np.concatenate(x) for x in zip(*found))

    def line(k: int) -> str:
        ei, ej = edges[hi[k]], edges[hj[k]]
        t = s3[k] / (s3[k] - s4[k])
        x = pts[ei[0]] + t * (pts[ei[1]] - pts[ei[0]])
        return f"edges {ei[0]}-{ei[1]} and {ej[0]}-{ej[1]} cross at {_xy(x)} (quads overlap)"

    return _capped((line(k) for k in range(hi.size)), hi.size, "crossing edge pairs")


def _area(area: np.ndarray, regions: list, frame: _Frame, rtol: float, band: float = 0.0
          ) -> list[str]:
    """The mesh covers the domain's area (within ``band``, local units, where chords of the
    boundary are allowed)."""
    target = sum(abs(polygon_area(ext)) - sum(abs(polygon_area(h)) for h in holes)
                 for ext, holes in regions)
    got = float(area.sum())
    if abs(got - target) <= rtol * abs(target) + band:
        return []
    s2 = frame.scale**2
    rel = abs(got - target) / abs(target) if target else float("inf")
    return [(f"mesh area {got * s2:.10g} differs from the domain area {target * s2:.10g} "
            f"(relative difference {rel:.3g})")]


def _on_domain_boundary(pts: np.ndarray, p: np.ndarray, bedges: np.ndarray, regions: list,
                        frame: _Frame) -> list[str]:
    """Every mesh boundary vertex lies on the domain boundary."""
    tree = shapely.STRtree(shapely.linestrings(domain_segments(regions)))
    bv = np.unique(bedges)
    hit = np.zeros(len(bv), dtype=bool)
    if len(bv):
        hit[tree.query(shapely.points(p[bv]), predicate="dwithin", distance=frame.eps)[0]] = True
    bad_v = bv[~hit]
    dist = np.zeros(0)
    if len(bad_v):
        _, dist = tree.query_nearest(shapely.points(p[bad_v]), return_distance=True,
                                     all_matches=False)
    return _capped(
        (f"boundary vertex {v} at {_xy(pts[v])} is off the domain boundary "
         f"(distance {dist[k] * frame.scale:.3g})" for k, v in enumerate(bad_v)),
        bad_v.size, "boundary vertices off the domain boundary",
    )


def _fidelity(pts: np.ndarray, p: np.ndarray, bedges: np.ndarray, regions: list,
              frame: _Frame, tolerance: Tolerance, min_size: float = 0.0
              ) -> tuple[list[str], float]:
    """The mesh boundary and the domain boundary stay within the tolerance of each other, both
    densified (`fidelity.hausdorff`'s samples); reasons, and the area the tolerance allows
    between them (local units: the sum of each edge's length times its tolerance)."""
    dom = domain_segments(regions)
    if not len(bedges) or not len(dom):
        return [], 0.0
    seg = np.stack([p[bedges[:, 0]], p[bedges[:, 1]]], axis=1)
    length = np.hypot(*(seg[:, 1] - seg[:, 0]).T)
    vmax = np.zeros(len(p))
    np.maximum.at(vmax, bedges.ravel(), np.repeat(length, 2))
    local = np.maximum(np.maximum(vmax[bedges[:, 0]], vmax[bedges[:, 1]]),
                       min_size / frame.scale)
    tol = np.maximum(tolerance.at(local * frame.scale) / frame.scale, frame.eps)
    t = np.linspace(0.0, 1.0, FIDELITY_SAMPLES + 2)
    mesh_tree = shapely.STRtree(shapely.linestrings(seg))
    dom_tree = shapely.STRtree(shapely.linestrings(dom))
    out: list[str] = []
    for src, tree, mesh_side in ((seg, dom_tree, True), (dom, mesh_tree, False)):
        xy = (src[:, None, 0] + t[None, :, None] * (src[:, None, 1] - src[:, None, 0]))
        xy = xy.reshape(-1, 2)
        near, d = tree.query_nearest(shapely.points(xy), return_distance=True,
                                     all_matches=False)
        near = near[1]
        owner = np.repeat(np.arange(len(src)), len(t))
        allowed = tol[owner] if mesh_side else tol[near]
        bad = np.flatnonzero(d > allowed * (1 + 1e-9))
        if mesh_side:
            bad = np.unique(owner[bad])
            out += _capped(
                (f"boundary edge {bedges[e, 0]}-{bedges[e, 1]} runs "
                 f"{d[owner == e].max() * frame.scale:.3g} from the domain boundary "
                 f"(tolerance {tol[e] * frame.scale:.3g})" for e in bad),
                bad.size, "boundary edges off the domain boundary")
        else:
            _, first = np.unique(xy[bad], axis=0, return_index=True)
            bad = bad[np.sort(first)]  # a vertex ends one segment and starts the next
            out += _capped(
                (f"domain boundary point {_xy(xy[k] * frame.scale + frame.center)} is "
                 f"{d[k] * frame.scale:.3g} from the mesh boundary (tolerance "
                 f"{allowed[k] * frame.scale:.3g})" for k in bad),
                bad.size, "domain boundary points off the mesh boundary")
    return out, float((tol * length).sum())


def boundary_distance(points: np.ndarray, quads: np.ndarray, domain: Any) -> float:
    """Hausdorff distance (domain units) between the mesh boundary and the domain boundary,
    both densified as `check` measures them."""
    from .topology import boundary_edges

    pts = np.asarray(points, dtype=np.float64)
    regions = _regions(domain)
    be = boundary_edges(np.asarray(quads, dtype=np.int64))
    a, b = hausdorff(pts[be], domain_segments(regions), FIDELITY_SAMPLES)
    return max(a, b)


FIDELITY_SAMPLES = 3
"""Interior samples per segment where `check` measures the boundary's Hausdorff distance."""

def _turning_vertices(ring: np.ndarray) -> np.ndarray:
    """Vertices of an open ring where the boundary turns by more than `CORNER_TURN_DEG`."""
    if len(ring) < 3:
        return ring[:0]
    v_in = ring - np.roll(ring, 1, axis=0)
    v_out = np.roll(ring, -1, axis=0) - ring
    turn = np.degrees(np.abs(np.arctan2(v_in[:, 0] * v_out[:, 1] - v_in[:, 1] * v_out[:, 0],
                                        np.sum(v_in * v_out, axis=1))))
    return ring[turn > CORNER_TURN_DEG]


def _corners_kept(corners: np.ndarray, frame: _Frame, p: np.ndarray, used: np.ndarray,
                  what: str) -> list[str]:
    """Each corner coincides (within eps) with a used mesh vertex."""
    if len(corners) == 0:
        return []
    local = frame.to_local(corners)
    vid = np.flatnonzero(used)
    k, v = _box_pairs(local - frame.eps, local + frame.eps, p[vid], p[vid])
    d = np.hypot(*(p[vid[v]] - local[k]).T)
    found = np.zeros(len(corners), dtype=bool)
    found[k[d <= frame.eps]] = True
    missing = np.flatnonzero(~found)
    return _capped(
        (f"{what} {_xy(corners[k])} is not a mesh vertex" for k in missing),
        missing.size, f"{what}s missing",
    )
