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
from .geometry import polygon_area
from .policy import Bound, Names
from .policy import get as get_policy
from .seeding import Seeds, seed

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
        """Reasons the mesh breaks an invariant (empty when valid), against the seeded domain."""
        from .validate import check

        corners = self.seeds.points[self.seeds.corner] if self.seeds is not None else None
        target = seeded_domain(self.seeds) if self.seeds is not None else self.domain
        return check(self.points, self.quads, target, corners=corners)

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


LAYER_TARGETS = {"holes": ("hole",), "outer": ("outer",), "all": ("hole", "outer")}


def engine_frame(bounds) -> tuple[np.ndarray, float]:
    """(center, scale) of the engine's coordinates: ``(x - center) / scale``, the domain's
    bounding box centred at 0 with its larger side 1."""
    xmin, ymin, xmax, ymax = bounds
    return np.array([0.5 * (xmin + xmax), 0.5 * (ymin + ymax)]), max(xmax - xmin, ymax - ymin)


def mesh(domain: Any, size: float | None = None, *, policy: str = DEFAULT_POLICY,
         smooth: bool = True, max_elements: int = 5_000_000, validate: bool = True,
         boundary_layers: int = 0, bl_thickness: float | None = None, bl_growth: float = 1.2,
         bl_on: str = "holes", weights: Any = None, cleanup: bool = True,
         callback: Callable[[Any, int], None] | None = None) -> Mesh:
    """Mesh a planar domain with all quads by the advancing front.

    ``domain``: a path (GeoJSON / WKT), a GeoJSON dict, WKT text, a shapely geometry, a Domain,
    or coordinate lists. ``size`` is the approximate element size s_a in domain units
    (default: 0.05 times the larger side of the bounding box). ``boundary_layers`` N > 0 adds N
    layers (first height ``bl_thickness``, default size / 10, growing by ``bl_growth``) along
    the boundaries ``bl_on`` ("holes", "outer" or "all") with the paper's split templates.
    ``policy`` is a registered name (``quadfront.POLICIES``). ``weights`` (a learned policy
    only) replaces the shipped weights: a ``.npz`` path or a ``PolicyWeights``. ``cleanup`` runs
    the topological clean-up of extraordinary points (``quadfront.cleanup``) after smoothing;
    ``smooth=False`` skips it too. ``callback(front, step)`` is called by the advancing loop of
    each region every ``engine.advance.CALLBACK_EVERY`` steps and at its end (``front`` the
    ``engine.protocol.Front``, read-only; e.g. progress); the mesh does not depend on it.
    """
    size = _check_options(size, policy, max_elements)
    bound = policy_weights(policy, weights)
    _check_layer_options(boundary_layers, bl_thickness, bl_growth, bl_on)
    dom = _domain.load(domain)
    t0 = time.perf_counter()
    xmin, ymin, xmax, ymax = dom.bounds
    span = max(xmax - xmin, ymax - ymin)
    if size is None:
        size = 0.05 * span
    if size < 1e-9 * span:
        raise SizeError(f"size {size:g} is absurdly small for a domain {span:g} across")
    seeds = seed(dom, size, max_elements=max_elements)
    center, scale = engine_frame(dom.bounds)
    pts_n = (seeds.points - center) / scale
    size_n = size / scale
    sizes_n = np.asarray(seeds.size, float) / scale
    all_points = [seeds.points.copy()]
    n_total = len(seeds.points)
    all_quads = []
    regions = []
    fallbacks: dict[str, int] = {}
    cleanup_edits: dict[str, int] = {}
    rs_raised = 0
    types: dict[str, int] = {}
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
    n_seeds = len(seeds.points)
    points, quads, parent_edge = _compact(points, quads, n_seeds, parent_edge)
    if smooth and len(quads):
        from .fallback import improve_worst
        from .smoothing import smooth as _smooth

        points = _smooth(points, quads, _first(len(points), n_seeds))
        points[:n_seeds] = seeds.points
        patched = 0
        for _pass in range(3):
            pn = (points - center) / scale
            pn, quads, region, done = improve_worst(pn, quads, region, _first(len(points), n_seeds),
                                                    _advance_patch)
            if not done:
                break
            patched += done
            points = np.vstack([points, pn[len(points):] * scale + center])
            points = _smooth(points, quads, _first(len(points), n_seeds))
            points[:n_seeds] = seeds.points
        if patched:
            fallbacks["quality_repatch"] = patched
            points, quads, parent_edge = _compact(points, quads, n_seeds, parent_edge)
        if cleanup:
            from .cleanup import reduce_eps

            points, quads, region, cleanup_edits = reduce_eps(points, quads, region,
                                                              _first(len(points), n_seeds))
            points, quads, parent_edge = _compact(points, quads, n_seeds, parent_edge)
        # last: max-min moves of the vertices around the quads still below the threshold
        from .smoothing import optimize_worst

        points, raised = optimize_worst(points, quads, _first(len(points), n_seeds))
        if raised:
            fallbacks["worst_optimized"] = raised
        # and of the least square quads (short edges, sharp or flat corners) by their R^s
        def raise_rs(points, quads):
            return optimize_worst(points, quads, _first(len(points), n_seeds), key="rs",
                                  threshold=RS_RAISE, rings=2, sweeps=10)

        points, rs_raised = raise_rs(points, quads)
        points[:n_seeds] = seeds.points
        # the quads that are still far from square (a flat strip where a coarse edge meets
        # fine quads): their patch re-advanced, kept when its worst R^s is better
        pn = (points - center) / scale
        pn, quads, region, squared = improve_worst(pn, quads, region,
                                                   _first(len(points), n_seeds), _advance_patch,
                                                   threshold=RS_REPATCH, key="rs")
        if squared:
            fallbacks["squareness_repatch"] = squared
            points = np.vstack([points, pn[len(points):] * scale + center])
            points, quads, parent_edge = _compact(points, quads, n_seeds, parent_edge)
            points, _ = raise_rs(points, quads)
            points[:n_seeds] = seeds.points
    bedges, btags = _boundary(quads, seeds, parent_edge)
    layer_info = None
    if boundary_layers:
        points, quads, region, bedges, btags, layer_info = _add_layers(
            points, quads, region, bedges, btags, boundary_layers,
            bl_thickness if bl_thickness is not None else size / 10.0, bl_growth, bl_on)
    t1 = time.perf_counter()
    rejected = fallbacks.pop("vertex_rejected", 0)
    loops_closed = fallbacks.pop("loops_closed_by_last_resort", 0)
    steps = sum(types.values())
    total = sum(fallbacks.values())
    info = {
        "policy": policy,
        "size": size,
        "time_s": t1 - t0,
        "steps": steps,
        "fallbacks": fallbacks,
        "fallbacks_total": total,
        "fallback_rate": total / steps if steps else 0.0,
        "candidates_rejected": rejected,
        "loops_closed_by_last_resort": loops_closed,
        "type_counts": types,
        "cleanup_edits": cleanup_edits,
        "rs_raised": rs_raised,
    }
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
                     cleanup=cleanup)
            m.info["policy"] = policy
            m.info["fallbacks"]["whole_mesh_by_rules"] = 1
            m.info["fallbacks_total"] += 1
            m.info["refused_mesh"] = reasons[:3]
            return m
        if reasons:
            raise MeshingError("engine produced an invalid mesh (please report): "
                               + "; ".join(reasons[:3]))
    return m


def _check_layer_options(n, thickness, growth, on):
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0 or n > 100:
        raise OptionError(f"boundary layers must be a whole number from 0 to 100, got {n!r}")
    if thickness is not None and not (isinstance(thickness, (int, float)) and
                                      math.isfinite(thickness) and thickness > 0):
        raise OptionError(f"boundary-layer thickness must be a positive number, got {thickness!r}")
    if not (isinstance(growth, (int, float)) and math.isfinite(growth) and growth > 0):
        raise OptionError(f"boundary-layer growth must be a positive number, got {growth!r}")
    if on not in LAYER_TARGETS:
        raise OptionError(f"--bl-on must be one of {', '.join(LAYER_TARGETS)}, got {on!r}")


def _add_layers(points, quads, region, bedges, btags, n, thickness, growth, on):
    """Boundary layers (paper §3.1, Fig. 7) after meshing; returns the new mesh and report fields."""
    from . import quality
    from .layers import add_layers

    sel = np.isin(btags, LAYER_TARGETS[on])
    if not sel.any():
        raise OptionError(f"the domain has no '{on}' boundary to put layers on")
    before = quality.report(points, quads)
    from .layers import _interior_ep_count, make_room, stack_height

    points0, quads0 = points, quads
    room = make_room(points, quads, region, bedges[sel], stack_height(n, thickness, growth),
                     _mesh_annulus)
    points, quads, region = room.points, room.quads, room.region
    if room.new_id is not None:
        bedges = room.new_id[bedges]
    res = add_layers(points, quads, bedges[sel], n_layers=n, thickness=thickness, growth=growth,
                     region=region)
    parent = {}
    for (a, b), mids in res.edge_splits.items():
        chain = [a, *mids, b]
        for u, v in zip(chain[:-1], chain[1:]):
            parent[(min(u, v), max(u, v))] = (min(a, b), max(a, b))
    old = {(min(int(a), int(b)), max(int(a), int(b))): t for (a, b), t in zip(bedges, btags)}
    from .quality import boundary_edges as _be

    nb = _be(res.quads)
    tags = []
    for a, b in nb:
        e = (min(int(a), int(b)), max(int(a), int(b)))
        tags.append(old.get(parent.get(e, e), "outer"))
    shared = [(a, b) for (a, b), t in zip(bedges, btags) if t == "shared"]
    nb_all = np.vstack([nb, np.array(shared, np.int64).reshape(-1, 2)])
    tags_all = np.array(tags + ["shared"] * len(shared))
    # the split leaves some interior quads next to a thinned stack distorted (a vertex of the
    # old mesh now flat between a stack and its neighbours): a max-min pass on the vertices
    # the layers did not place or move (the layer vertices, the boundary and the shared curves
    # stay put, so heights and growth are as measured), which never lowers a star's worst
    from .smoothing import optimize_worst

    held = np.ones(len(res.points), bool)
    held[:len(points)] = np.any(res.points[:len(points)] != points, axis=1)
    held[nb_all.ravel()] = True
    layered, _ = optimize_worst(res.points, res.quads, held)
    info = res.report()
    info["aspect_worst_without_layers"] = before["aspect_worst"]
    info["sj_worst_without_layers"] = before["sj_worst"]
    # EPs the layers added, counted against the mesh without layers (the bands included)
    info["layer_eps_added"] = int(_interior_ep_count(res.quads, len(res.points))
                                  - _interior_ep_count(quads0, len(points0)))
    info["layer_bands"] = room.banded
    info["layer_warning_text"] = room.notes + list(res.warnings)
    info["layer_warnings"] = len(info["layer_warning_text"])
    return layered, res.quads, res.region.astype(np.int32), nb_all.astype(np.int64), \
        tags_all, info


def _mesh_annulus(xy, loops):
    """Mesh the region between boundary-layer room and the rest of the mesh (`make_room`):
    ``loops`` (outer CCW, inner CW) are ids into ``xy``; returns new points and quads."""
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    center, scale = 0.5 * (lo + hi), float(max(hi - lo))
    pn = (xy - center) / scale
    sizes = np.zeros(len(pn))
    for lp in loops:
        e = np.linalg.norm(np.roll(pn[lp], -1, axis=0) - pn[lp], axis=1)
        sizes[lp] = 0.5 * (e + np.roll(e, 1))
    fb: dict[str, int] = {}
    newp, quads = _mesh_region(pn, sizes, loops, float(sizes.max()), fb, {}, shared=True,
                               edge_splits={})
    return newp * scale + center, quads


def _mesh_region(pts_n, sizes_n, loops, size_n, fallbacks, types, shared=False,
                 edge_splits=None, policy=None, callback=None):
    """Run the engine on one region with the bound ``policy`` (None: the rules); returns
    (new points (normalised), quads on local ids)."""
    from .engine.advance import advance
    from .fallback import close_remaining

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
        def adv(pts, lps, bnd, sizes, mx):
            e = max(64, int(4 * sum(len(lp) for lp in lps) ** 2 / 16))
            r2 = advance(pts, lps, bnd, expected_quads=e, cell=2.0 * float(np.median(sizes[np.concatenate(lps)])),
                         seed_size=np.maximum(sizes, 1e-12), max_size=mx,
                         policy=policy_weights("rules"))
            return r2
        bnd = np.concatenate([boundary, np.zeros(len(points) - len(P), np.int64)])
        try:
            points, quads, _ = close_remaining(points, quads, res.remaining, bnd, size_n, adv,
                                               fallbacks)
            fallbacks["loops_closed_by_last_resort"] = \
                fallbacks.get("loops_closed_by_last_resort", 0) + len(res.remaining)
        except MeshingError:
            from .fallback import region_split, region_split_fine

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


PATCH_SIZE_CELLS = 200   # size-field grid of a re-meshed patch (a few dozen seeds)


def _advance_patch(pts, lps, bnd, sizes, mx):
    """The engine on the hole of a removed patch (normalised coordinates)."""
    from .engine.advance import advance

    e = max(64, int(4 * sum(len(lp) for lp in lps) ** 2 / 16))
    cell = 2.0 * float(np.median(sizes[np.concatenate(lps)]))
    return advance(pts, lps, bnd, expected_quads=e, cell=cell,
                   seed_size=np.maximum(sizes, 1e-12), max_size=mx, size_cells=PATCH_SIZE_CELLS,
                   policy=policy_weights("rules"))


RS_RAISE = 0.4
"""Quads of squareness R^s below this get a last max-min pass on R^s (``optimize_worst``)."""

RS_REPATCH = 0.3
"""Quads still below this squareness after that pass get their patch re-advanced
(``improve_worst(key="rs")``)."""


def _first(n, k):
    """(n,) mask of the first k vertices (the seeds, which never move)."""
    mask = np.zeros(n, bool)
    mask[:k] = True
    return mask


def _compact(points, quads, n_fixed, parent_edge):
    """Drop interior points no quad uses (the boundary seeds keep their ids); returns the
    points, the quads and ``parent_edge`` (split boundary edge -> its seed edge) renumbered."""
    used = np.zeros(len(points), bool)
    used[quads.ravel()] = True
    used[:n_fixed] = True
    if used.all():
        return points, quads, parent_edge
    new_id = np.cumsum(used) - 1
    parent_edge = {(int(min(new_id[a], new_id[b])), int(max(new_id[a], new_id[b]))): v
                   for (a, b), v in parent_edge.items()}
    return points[used], new_id[quads], parent_edge


def _boundary(quads, seeds, parent_edge):
    from .quality import boundary_edges

    be = boundary_edges(quads)

    def tag(a, b):
        e = (min(a, b), max(a, b))
        return seeds.boundary_tag.get(parent_edge.get(e, e), "outer")
    tags = np.array([tag(int(a), int(b)) for a, b in be], dtype=object)
    shared = [k for k, v in seeds.boundary_tag.items() if v == "shared"]
    if shared:
        se = np.array(shared, np.int64)
        be = np.vstack([be, se])
        tags = np.concatenate([tags, np.array(["shared"] * len(se), dtype=object)])
    return be.astype(np.int64), tags.astype(str)
