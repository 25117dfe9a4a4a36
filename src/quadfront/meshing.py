"""The public meshing verb and the Mesh it returns."""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import domain as _domain
from . import quality as _quality
from .errors import MeshingError, OptionError, SizeError
from .fidelity import (Tolerance, chord_deviation, input_segments, project, ring_arrays,
                       split_curves)
from .geometry import polygon_area
from .layers import add_layers_to_mesh, check_layer_options
from .policy import REPATCH_POLICY, Bound, Names
from .policy import get as get_policy
from ._touching import boundary_tags, chord_edges
from ._touching import split as split_touching
from .seeding import MIN_SIZE_DIVISOR, Seeds, seed
from .validate import boundary_distance

POLICIES = Names()
"""The registered policy names (``quadfront.policy.register``), a live view."""
DEFAULT_POLICY = "rules"
_WEIGHTS: dict = {}


def policy_weights(policy: str, weights: Any = None) -> Bound:
    """The policy ``policy`` bound to its weights (``quadfront.policy.Bound``), loaded once.

    ``weights`` overrides the shipped file of a learned policy: a path to a weights ``.npz``,
    a ``PolicyWeights``, the engine tuple itself (``PolicyWeights.arrays(noise)``, as the RL
    episodes pass it) or a ``policy.learned.Recording`` of them; a policy without weights
    ignores it.
    """
    if weights is not None:
        return get_policy(policy).bind(weights)
    if policy not in _WEIGHTS:
        _WEIGHTS[policy] = get_policy(policy).bind()
    return _WEIGHTS[policy]


@dataclass
class Mesh:
    """An all-quad mesh: points (n, 2), counter-clockwise quads (m, 4), region id per quad."""

    points: np.ndarray
    quads: np.ndarray
    region: np.ndarray
    boundary_edges: np.ndarray
    boundary_tag: np.ndarray
    info: dict = field(default_factory=dict)
    domain: Any = None
    seeds: Seeds | None = None

    def quality(self) -> dict:
        """The quality report of DESIGN.md (plus time_s when meshed here)."""
        return _quality.report(self.points, self.quads, time_s=self.info.get("time_s"))

    def report(self) -> dict:
        """Quality report plus meshing facts (policy, fallbacks, update types, time)."""
        rep = dict(self.info)
        rep.update(self.quality())
        return rep

    def validate(self) -> list[str]:
        """Reasons the mesh breaks an invariant (empty when valid), against the input domain:
        its boundary within the boundary tolerance of the domain's (``quadfront.fidelity``),
        every kept input vertex a mesh vertex."""
        from .validate import check

        corners = self.seeds.points[self.seeds.corner] if self.seeds is not None else None
        target = self.domain if self.domain is not None else seeded_domain(self.seeds)
        floor = self.info.get("size", 0.0) / MIN_SIZE_DIVISOR
        return check(self.points, self.quads, target, corners=corners,
                     boundary_tolerance=self.info.get("boundary_tolerance"), min_size=floor)

    def to_meshio(self):
        from .io import to_meshio

        return to_meshio(self.points, self.quads, self.region)

    def write(self, path: str | Path) -> Path:
        from .io import write

        return write(path, self.points, self.quads, region=self.region,
                     boundary_edges=self.boundary_edges, boundary_tag=self.boundary_tag)

    def plot(self, ax=None, **kw):
        from .plot import plot

        return plot(self.points, self.quads, ax=ax, region=self.region, **kw)

    def save_png(self, path: str | Path, **kw) -> Path:
        from .plot import save_png

        return save_png(path, self.points, self.quads, **kw)


def seeded_domain(seeds: Seeds) -> _domain.Domain:
    """The polygonal domain the seeds describe (what the mesh covers exactly)."""
    regions = []
    for loops in seeds.loops:
        rings = [seeds.points[lp] for lp in loops]
        regions.append(_domain.Region(exterior=rings[0], holes=tuple(rings[1:])))
    return _domain.Domain(regions=tuple(regions))


def _check_options(size, policy, max_elements):
    if policy not in POLICIES:
        raise OptionError(f"unknown policy '{policy}' (available: {', '.join(POLICIES)})")
    if size is not None:
        try:
            size = float(size)
        except (TypeError, ValueError):
            raise SizeError(f"size must be a number, got {size!r}") from None
        if not math.isfinite(size) or size <= 0:
            raise SizeError(f"size must be a positive finite number, got {size}")
    if max_elements is not None and max_elements <= 0:
        raise OptionError("max_elements must be positive")
    return size


def mesh(domain: Any, size: float | None = None, *, policy: str = DEFAULT_POLICY,
         smooth: bool = True, max_elements: int = 5_000_000, validate: bool = True,
         boundary_layers: int = 0, bl_thickness: float | None = None, bl_growth: float = 1.2,
         bl_on: str = "holes", weights: Any = None, cleanup: bool | str = True,
         callback: Callable[[Any, int], None] | None = None,
         boundary_tolerance: Any = None, keep_vertices: bool = False) -> Mesh:
    """Mesh a planar domain with all quads by the advancing front.

    ``domain``: a path (GeoJSON / WKT), a GeoJSON dict, WKT text, a shapely geometry, a Domain,
    or coordinate lists. ``size`` is the approximate element size s_a in domain units
    (default: 0.05 times the larger side of the bounding box). ``boundary_layers`` N > 0 adds N
    layers (first height ``bl_thickness``, default size / 10, growing by ``bl_growth``) along
    the boundaries ``bl_on`` ("holes", "outer" or "all") with the paper's split templates.
    ``policy`` is a registered name (``quadfront.POLICIES``). ``weights`` (a learned policy
    only) replaces the shipped weights: a ``.npz`` path or a ``PolicyWeights``. ``cleanup`` picks
    the topological clean-up of extraordinary points after smoothing: "greedy"
    (``quadfront.improve.cleanup``), "learned" (``quadfront.improve.learned_cleanup``) or
    "none"; True is the default one, False "none"; ``smooth=False`` skips it too. ``callback(front, step)`` is called by the advancing loop of
    each region every ``engine.advance.CALLBACK_EVERY`` steps and at its end (``front`` the
    ``engine.protocol.Front``, read-only; e.g. progress); the mesh does not depend on it.
    ``boundary_tolerance``: how far the mesh boundary may run from the input boundary
    (``"0.05h"``, the default: 0.05 times the local element size; a number: domain units);
    ``keep_vertices`` makes every input vertex a mesh vertex.
    """
    from .improve import pipeline

    size = _check_options(size, policy, max_elements)
    cleanup = pipeline.cleanup_kind(cleanup)
    bound = policy_weights(policy, weights)
    check_layer_options(boundary_layers, bl_thickness, bl_growth, bl_on)
    dom = _domain.load(domain)
    t0 = time.perf_counter()
    size = _element_size(size, dom.bounds)
    tolerance = Tolerance.parse(boundary_tolerance)
    # a region whose boundary passes a point twice is meshed as simple pieces sharing chords
    pieces, piece_region = split_touching(dom, size)
    seeds = seed(pieces, size, max_elements=max_elements, boundary_tolerance=tolerance,
                 keep_vertices=keep_vertices)
    seeds.boundary_tag = boundary_tags(seeds.boundary_tag, seeds.loops, seeds.points, dom,
                                       piece_region)
    center, scale = _domain.unit_frame(dom.bounds)
    fallbacks: dict[str, int] = {}
    types: dict[str, int] = {}
    points, quads, region, parent_edge = _mesh_regions(seeds, center, scale, size, bound,
                                                       fallbacks, types, callback)
    segments = input_segments(dom)
    if parent_edge:  # split seed edges: their new vertex goes onto the input boundary
        _place_split_vertices(points, quads, parent_edge, dom, tolerance, size)
    pm = pipeline.PipelineMesh(points, quads, region, parent_edge, seeds.points, center, scale,
                               fallbacks, policy_weights(REPATCH_POLICY))
    pm.compact()
    if smooth and len(pm.quads):
        pipeline.run(pm, cleanup=cleanup)
    points, quads, region = pm.points, pm.quads, piece_region[pm.region]
    bedges, btags = _boundary(quads, seeds, pm.parent_edge, chord_edges(seeds.loops, piece_region))
    layer_info = None
    if boundary_layers:
        points, quads, region, bedges, btags, layer_info = add_layers_to_mesh(
            points, quads, region, bedges, btags, boundary_layers,
            bl_thickness if bl_thickness is not None else size / 10.0, bl_growth, bl_on,
            on_boundary=lambda xy: project(xy, segments))
    info = _info(policy, size, time.perf_counter() - t0, fallbacks, types, pm)
    info["boundary_tolerance"] = str(tolerance)
    info["cleanup"] = cleanup
    info["boundary_distance"] = boundary_distance(points, quads, dom)
    if layer_info is not None:
        info.update(layer_info)
    m = Mesh(points=points, quads=quads.astype(np.int64), region=region, boundary_edges=bedges,
             boundary_tag=btags, info=info, domain=dom, seeds=seeds)
    if validate:
        reasons = m.validate()
        if reasons and policy != "rules":
            # the guard's last word on a learned policy: its whole mesh is refused and the
            # rules policy meshes the domain instead (counted; seen only at the float limit,
            # e.g. a domain 1e-6 across at an offset of 1e7)
            m = mesh(domain, size, policy="rules", smooth=smooth,
                     max_elements=max_elements, validate=True, boundary_layers=boundary_layers,
                     bl_thickness=bl_thickness, bl_growth=bl_growth, bl_on=bl_on,
                     cleanup=cleanup, boundary_tolerance=tolerance,
                     keep_vertices=keep_vertices)
            _refused(m, policy, reasons)
        elif reasons:
            raise MeshingError("engine produced an invalid mesh (please report): "
                               + "; ".join(reasons[:3]))
    return m


def _place_split_vertices(points, quads, parent_edge, dom, tolerance, size):
    """The new vertex of each split seed edge onto the input boundary (in place), on the curve
    the edge is the chord of (``fidelity.split_curves``): its midpoint projected there, or where
    the halves skip the input vertices within their tolerance (each half has half the edge's
    tolerance), on the way from there to the skipped vertex farthest from the edge, as far as
    the vertex's quads stay convex."""
    split = {}
    for (u, v), (a, b) in parent_edge.items():
        split[max(u, v)] = (a, b)
    mids = np.array(sorted(split), dtype=np.int64)
    ab = np.array([split[m] for m in mids], dtype=np.int64)
    pa, pb = points[ab[:, 0]], points[ab[:, 1]]
    curves = split_curves(pa, pb, points[mids], ring_arrays(dom))
    for m, xa, xb, (near, skipped, segs) in zip(mids, pa, pb, curves):
        points[m] = near
        if not len(skipped) or _halves_off(xa, xb, near, skipped, tolerance, size) == 0.0:
            continue
        around = quads[np.any(quads == m, axis=1)]
        far = skipped[np.argmax(chord_deviation(skipped, np.repeat(xa[None], len(skipped), 0),
                                                np.repeat(xb[None], len(skipped), 0)))]
        best, best_off = near, _halves_off(xa, xb, near, skipped, tolerance, size)
        for f in (1.0, 0.8, 0.6, 0.4, 0.2):
            xy = project((near + f * (far - near))[None], segs)[0]
            points[m] = xy
            off = _halves_off(xa, xb, xy, skipped, tolerance, size)
            if off < best_off and _convex(points[around]):
                best, best_off = xy, off
            if best_off == 0.0:
                break
        points[m] = best


def _halves_off(xa, xb, xm, skipped, tolerance, size) -> float:
    """How far beyond its tolerance a skipped input vertex runs from the nearer of the halves
    ``xa xm`` and ``xm xb`` (each's tolerance at its own length); 0 when all are within."""
    k = len(skipped)
    off = np.full(k, np.inf)
    for p, q in ((xa, xm), (xm, xb)):
        d = chord_deviation(skipped, np.repeat(p[None], k, 0), np.repeat(q[None], k, 0))
        tol = float(tolerance.at(max(float(np.hypot(*(q - p))), size / 8.0)))
        off = np.minimum(off, d - 0.9 * tol)
    return float(max(off.max(), 0.0))


def _convex(q: np.ndarray) -> bool:
    """Every quad of ``q`` (k, 4, 2) strictly convex, counter-clockwise."""
    d = np.roll(q, -1, axis=1) - q
    cross = d[:, :, 0] * np.roll(d, -1, axis=1)[:, :, 1] - d[:, :, 1] * np.roll(d, -1, axis=1)[:, :, 0]
    return bool(np.all(cross > 0))


def _element_size(size, bounds) -> float:
    """The element size: ``size``, or 0.05 times the larger side of the bounding box."""
    xmin, ymin, xmax, ymax = bounds
    span = max(xmax - xmin, ymax - ymin)
    if size is None:
        size = 0.05 * span
    if size < 1e-9 * span:
        raise SizeError(f"size {size:g} is absurdly small for a domain {span:g} across")
    return size


def _mesh_regions(seeds, center, scale, size, bound, fallbacks, types, callback=None):
    """Every region of the seeds meshed by the engine and the closures, in domain
    coordinates: (points (seeds first), quads, region per quad, parent_edge: split boundary
    edge -> its seed edge). ``fallbacks`` and ``types`` are counted into."""
    pts_n = (seeds.points - center) / scale
    size_n = size / scale
    sizes_n = np.asarray(seeds.size, float) / scale
    all_points = [seeds.points.copy()]
    n_total = len(seeds.points)
    all_quads = []
    regions = []
    parent_edge: dict[tuple[int, int], tuple[int, int]] = {}
    for r, loops in enumerate(seeds.loops):
        shared = any(seeds.boundary_tag.get((min(a, b), max(a, b))) == "shared"
                     for lp in loops for a, b in zip(lp, np.roll(lp, -1)))
        splits: dict[tuple[int, int], int] = {}
        newp, quads = _mesh_region(pts_n, sizes_n, loops, size_n, fallbacks, types, shared,
                                   splits, bound, callback)
        for (a, b), k in splits.items():
            mid = n_total + k
            parent_edge[(min(a, mid), max(a, mid))] = (min(a, b), max(a, b))
            parent_edge[(min(b, mid), max(b, mid))] = (min(a, b), max(a, b))
        quads = quads.copy()
        is_new = quads >= len(pts_n)
        quads[is_new] += n_total - len(pts_n)
        all_points.append(newp * scale + center)
        n_total += len(newp)
        all_quads.append(quads)
        regions.append(np.full(len(quads), r, np.int32))
    points = np.vstack(all_points)
    quads = np.vstack(all_quads) if all_quads else np.zeros((0, 4), np.int64)
    region = np.concatenate(regions) if regions else np.zeros(0, np.int32)
    return points, quads, region, parent_edge


def _info(policy, size, time_s, fallbacks, types, pm) -> dict:
    """The meshing facts of ``Mesh.info`` (``fallbacks`` loses its two non-fallback counts)."""
    rejected = fallbacks.pop("vertex_rejected", 0)
    loops_closed = fallbacks.pop("loops_closed_by_last_resort", 0)
    steps = sum(types.values())
    total = sum(fallbacks.values())
    return {
        "policy": policy,
        "size": size,
        "time_s": time_s,
        "steps": steps,
        "fallbacks": fallbacks,
        "fallbacks_total": total,
        "fallback_rate": total / steps if steps else 0.0,
        "candidates_rejected": rejected,
        "loops_closed_by_last_resort": loops_closed,
        "type_counts": types,
        "cleanup_edits": pm.cleanup_edits,
        "rs_raised": pm.rs_raised,
    }


def _refused(m: Mesh, policy: str, reasons: list[str]) -> None:
    """Mark the rules mesh ``m`` as standing in for the refused mesh of ``policy``."""
    m.info["policy"] = policy
    m.info["fallbacks"]["whole_mesh_by_rules"] = 1
    m.info["fallbacks_total"] += 1
    m.info["refused_mesh"] = reasons[:3]


def _mesh_region(pts_n, sizes_n, loops, size_n, fallbacks, types, shared=False,
                 edge_splits=None, policy=None, callback=None):
    """Run the engine on one region with the bound ``policy`` (None: the rules); returns
    (new points (normalised), quads on local ids)."""
    from .engine.advance import advance

    ids = np.unique(np.concatenate(loops))
    local = {int(g): i for i, g in enumerate(ids)}
    lp_local = [np.array([local[int(g)] for g in lp], np.int64) for lp in loops]
    P = pts_n[ids]
    sz = sizes_n[ids]
    area = sum(polygon_area(P[lp]) for lp in lp_local)
    med = float(np.median(sz))
    expected = int(abs(area) / max(med, 1e-12) ** 2 * 1.5) + len(P)
    cell = 2.0 * med
    boundary = np.ones(len(P), np.int64)
    res = advance(P, lp_local, boundary, expected_quads=expected, cell=cell, seed_size=sz,
                  max_size=size_n, policy=policy or policy_weights("rules"), callback=callback)
    for k, v in res.fallbacks.items():
        fallbacks[k] = fallbacks.get(k, 0) + v
    for k, v in res.type_counts.items():
        types[k] = types.get(k, 0) + v
    points, quads = res.points, res.quads
    if res.remaining:
        from .engine.closure import close_remaining

        bnd = np.concatenate([boundary, np.zeros(len(points) - len(P), np.int64)])
        try:
            points, quads, _ = close_remaining(points, quads, res.remaining, bnd, size_n,
                                               fallbacks, policy=policy_weights(REPATCH_POLICY))
            fallbacks["loops_closed_by_last_resort"] = \
                fallbacks.get("loops_closed_by_last_resort", 0) + len(res.remaining)
        except MeshingError:
            from .engine.splits import region_split, region_split_fine

            whole = region_split(P, lp_local)
            if whole is None and not shared:
                whole = region_split_fine(P, lp_local)
                if whole is not None:
                    for (a, b), mid in whole[2].items():
                        edge_splits[(int(ids[a]), int(ids[b]))] = mid - len(P)
            if whole is None:
                raise
            points = np.vstack([P, whole[0]])
            quads = whole[1]
            fallbacks["region_split"] = fallbacks.get("region_split", 0) + 1
    # back to global ids: boundary points keep their seed ids, new points follow
    out = quads.copy()
    is_b = quads < len(P)
    out[is_b] = ids[quads[is_b]]
    out[~is_b] = quads[~is_b] - len(P) + len(pts_n)
    return points[len(P):], out


def _boundary(quads, seeds, parent_edge, internal=frozenset()):
    """Boundary edges and their tags, plus the shared curves between regions (``internal``
    seed edges, the chords between pieces of one region, are not listed)."""
    from .topology import boundary_edges

    be = boundary_edges(quads)

    def tag(a, b):
        e = (min(a, b), max(a, b))
        return seeds.boundary_tag.get(parent_edge.get(e, e), "outer")
    tags = np.array([tag(int(a), int(b)) for a, b in be], dtype=object)
    shared = [k for k, v in seeds.boundary_tag.items() if v == "shared" and k not in internal]
    if shared:
        se = np.array(shared, np.int64)
        be = np.vstack([be, se])
        tags = np.concatenate([tags, np.array(["shared"] * len(se), dtype=object)])
    return be.astype(np.int64), tags.astype(str)
