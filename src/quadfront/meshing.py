"""The public meshing verb and the Mesh it returns."""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import domain as _domain
from . import embed as _embed
from . import quality as _quality
from .errors import MeshingError, OptionError
from .fidelity import (Tolerance, chord_deviation, input_segments, project, ring_arrays,
                       split_curves)
from .geometry import polygon_area
from .layers import add_layers_to_mesh, check_layer_options
from .policy import Bound, Names
from .policy import get as get_policy
from ._touching import boundary_tags, chord_edges
from ._touching import split as split_touching
from .seeding import MIN_SIZE_DIVISOR, Seeds, seed
from .tags import FacetTags, facet_tags
from .sizing import DEFAULT_ELEMENTS_PER_TURN, DEFAULT_GRADATION, Sizing, resolve
from .sizing.bands import cut as cut_bands
from .validate import boundary_distance

POLICIES = Names()
"""The registered policy names (``quadfront.policy.register``), a live view."""
DEFAULT_POLICY = "rules"
_PIN_ROUNDS = 6  # meshings at most: each cuts chords through the points no vertex could take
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
    constraints: tuple = ()
    """The embedded points and curves the mesh conforms to (``quadfront.embed.Constraint``)."""
    constraint_edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    """(k, 2) the mesh edges along the embedded curves."""
    constraint_tag: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    """(k,) the index in ``constraints`` of each constraint edge."""

    def constraint_nodes(self) -> dict[str, np.ndarray]:
        """Mesh vertex ids on each embedded constraint, by its name (upper case, as the node
        sets ``NS_<NAME>`` of an Abaqus file)."""
        reserved = {"BOUNDARY", *(str(t).upper() for t in np.unique(self.boundary_tag))}
        return _embed.node_sets(self.constraints, self.constraint_edges, self.constraint_tag,
                                self.points, reserved)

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
        floor = self.info.get("size_min", self.info.get("size", 0.0)) / MIN_SIZE_DIVISOR
        return check(self.points, self.quads, target, corners=corners,
                     boundary_tolerance=self.info.get("boundary_tolerance"), min_size=floor,
                     constraints=self.constraints)

    def to_meshio(self):
        from .io import to_meshio

        return to_meshio(self.points, self.quads, self.region)

    def facet_tags(self) -> FacetTags:
        """The tagged edges for solvers: outer, hole{j}, shared{a}_{b} (``quadfront.tags``)."""
        return facet_tags(self.points, self.quads, self.region,
                          boundary_edges=self.boundary_edges, boundary_tag=self.boundary_tag,
                          domain=self.domain)

    def to_skfem(self):
        """A scikit-fem ``MeshQuad`` with named ``boundaries`` (the facet tags' names) and
        ``subdomains`` ("region0", ...); needs scikit-fem (``quadfront[fem]``)."""
        from .fem import to_skfem

        return to_skfem(self.points, self.quads, self.region, self.facet_tags())

    def write(self, path: str | Path) -> Path:
        from .io import write

        return write(path, self.points, self.quads, region=self.region,
                     boundary_edges=self.boundary_edges, boundary_tag=self.boundary_tag,
                     domain=self.domain,
                     node_sets=self.constraint_nodes() if self.constraints else None,
                     lines=(self.constraint_edges, self.constraint_tag,
                            [c.name for c in self.constraints]) if self.constraints else None)

    def plot(self, ax=None, **kw):
        from .plot import plot

        kw.setdefault("lines", self.constraint_edges)
        return plot(self.points, self.quads, ax=ax, region=self.region, **kw)

    def save_png(self, path: str | Path, **kw) -> Path:
        from .plot import save_png

        kw.setdefault("lines", self.constraint_edges)
        return save_png(path, self.points, self.quads, **kw)

    def __repr__(self) -> str:
        regions = len(np.unique(self.region))
        return (f"<quadfront.Mesh: {len(self.quads)} quads, {len(self.points)} vertices, "
                f"{regions} region{'s' if regions != 1 else ''}, "
                f"policy {self.info.get('policy', '-')}>")

    def _figure(self, fmt: str) -> bytes:
        """The notebook figure: faces by scaled Jacobian, the quality summary as its title."""
        from .plot import render

        title = _quality.format_summary(self.quality()).replace("; ", "\n", 1)
        return render(self.points, self.quads, fmt=fmt, color="quality", title=title)

    def _repr_png_(self) -> bytes:
        return self._figure("png")

    def _repr_svg_(self) -> str | None:
        """SVG for meshes up to ``SVG_MAX_QUADS`` quads (None above: the PNG stands in)."""
        return self._figure("svg").decode() if len(self.quads) <= SVG_MAX_QUADS else None

    def _repr_html_(self) -> str:
        return _html(self.report(), self._repr_png_())

    def _repr_mimebundle_(self, include=None, exclude=None) -> dict:
        """One PNG rendered per display, shared by the HTML (figure + quality table)."""
        png = self._repr_png_()
        return {"text/plain": repr(self), "image/png": png, "text/html": _html(self.report(), png)}


SVG_MAX_QUADS = 5000
"""Above this many quads a Mesh shows itself in a notebook as PNG only (the SVG grows with it)."""

_HTML_ROWS = (("quads", "quads", "{:d}"), ("vertices", "vertices", "{:d}"),
              ("scaled Jacobian worst / mean", ("sj_worst", "sj_mean"), "{:.3f} / {:.3f}"),
              ("angle min / max (deg)", ("angle_min", "angle_max"), "{:.1f} / {:.1f}"),
              ("aspect ratio worst", "aspect_worst", "{:.2f}"),
              ("extraordinary points", "ep_frac", "{:.2%}"), ("R_fin", "r_fin", "{:.3f}"),
              ("policy", "policy", "{}"), ("guard fallbacks", "fallbacks_total", "{:d}"),
              ("time (s)", "time_s", "{:.2f}"))


def _html(rep: dict, png: bytes) -> str:
    """A figure and the quality table, side by side (the notebook's view of a Mesh)."""
    import base64
    import html

    rows = []
    for label, keys, fmt in _HTML_ROWS:
        keys = (keys,) if isinstance(keys, str) else keys
        if all(rep.get(k) is not None for k in keys):
            value = html.escape(fmt.format(*(rep[k] for k in keys)))
            rows.append(f"<tr><td style='text-align:left'>{label}</td><td>{value}</td></tr>")
    img = base64.b64encode(png).decode()
    return ("<div style='display:flex;gap:1em;align-items:flex-start'>"
            f"<img style='max-width:60%' src='data:image/png;base64,{img}'/>"
            f"<table>{''.join(rows)}</table></div>")


def seeded_domain(seeds: Seeds) -> _domain.Domain:
    """The polygonal domain the seeds describe (what the mesh covers exactly)."""
    regions = []
    for loops in seeds.loops:
        rings = [seeds.points[lp] for lp in loops]
        regions.append(_domain.Region(exterior=rings[0], holes=tuple(rings[1:])))
    return _domain.Domain(regions=tuple(regions))


def _repatcher(bound: Bound | None) -> Bound:
    """The bound policy that re-advances what ``bound``'s front leaves: itself when it says so
    (``Bound.repatch``), else the rules."""
    return bound if bound is not None and bound.repatch else policy_weights("rules")


def _check_options(policy, max_elements):
    if policy not in POLICIES:
        raise OptionError(f"unknown policy '{policy}' (available: {', '.join(POLICIES)})")
    if max_elements is not None and max_elements <= 0:
        raise OptionError("max_elements must be positive")


def mesh(domain: Any, size: Any = None, *, policy: str = DEFAULT_POLICY,
         smooth: bool = True, max_elements: int = 5_000_000, validate: bool = True,
         boundary_layers: int = 0, bl_thickness: float | None = None, bl_growth: float = 1.2,
         bl_on: str = "holes", weights: Any = None, cleanup: bool | str = True,
         callback: Callable[[Any, int], None] | None = None,
         boundary_tolerance: Any = None, keep_vertices: bool = False, embed: Any = None,
         elements_per_turn: float = DEFAULT_ELEMENTS_PER_TURN,
         gradation: float = DEFAULT_GRADATION, hold_size: bool = False, search: int = 1) -> Mesh:
    """Mesh a planar domain with all quads by the advancing front.

    ``domain``: a path (GeoJSON / WKT), a GeoJSON dict, WKT text, a shapely geometry, a Domain,
    or coordinate lists. ``size`` is the approximate element size s_a in domain units
    (default: 0.05 times the larger side of the bounding box), or a size field
    (``quadfront.sizing``): a callable h(x, y) on numpy arrays, a ``sizing.Distance`` /
    ``sizing.Grid`` or their dict forms, a ``.json`` / ``.npz`` path, or a list of these (their
    minimum); a ``size`` property on a GeoJSON polygon feature caps its region.
    ``elements_per_turn`` N: boundary edges per full turn of a curve (0: no curvature
    refinement); ``gradation`` G > 1: neighbouring elements differ in size by at most G;
    ``hold_size`` keeps the rows of converging fronts near the size (``engine.front.HOLD_ROWS``:
    fewer, larger elements in discs and rings, a few more extraordinary points).
    ``boundary_layers`` N > 0 adds N
    layers (first height ``bl_thickness``, default size / 10, growing by ``bl_growth``) along
    the boundaries ``bl_on`` ("holes", "outer" or "all") with the paper's split templates.
    ``policy`` is a registered name (``quadfront.POLICIES``). ``weights`` (a learned policy
    only) replaces the shipped weights: a ``.npz`` path or a ``PolicyWeights``. ``cleanup`` picks
    the topological clean-up of extraordinary points after smoothing: "greedy"
    (``quadfront.improve.cleanup``), "learned" (``quadfront.improve.learned_cleanup``) or
    "none"; True is the default one (learned; greedy with boundary layers), False "none";
    ``smooth=False`` skips it too. ``callback(front, step)`` is called by the advancing loop of
    each region every ``engine.advance.CALLBACK_EVERY`` steps and at its end (``front`` the
    ``engine.protocol.Front``, read-only; e.g. progress); the mesh does not depend on it.
    ``boundary_tolerance``: how far the mesh boundary may run from the input boundary
    (``"0.05h"``, the default: 0.05 times the local element size; a number: domain units);
    ``keep_vertices`` makes every input vertex a mesh vertex. ``embed``: points and polylines
    the mesh conforms to besides the domain's own (``quadfront.embed.parse`` reads them:
    shapely points and lines, GeoJSON geometries or features with a ``region`` property,
    (x, y) points, (n, 2) polylines); their vertices become mesh vertices and their segments
    chains of mesh edges (``Mesh.constraint_edges``). ``search`` K > 1 (policy "net"): the
    best of K episodes by R_fin (``quadfront.search``).
    """
    from .improve import pipeline

    if search != 1:
        from .search import best_of

        kw = dict(smooth=smooth, max_elements=max_elements, validate=validate,
                  boundary_layers=boundary_layers, bl_thickness=bl_thickness,
                  bl_growth=bl_growth, bl_on=bl_on, cleanup=cleanup, callback=callback,
                  boundary_tolerance=boundary_tolerance, keep_vertices=keep_vertices,
                  embed=embed, elements_per_turn=elements_per_turn, gradation=gradation,
                  hold_size=hold_size)
        return best_of(mesh, domain, size, search, policy, weights, kw)

    _check_options(policy, max_elements)
    cleanup = pipeline.cleanup_kind(cleanup, layers=bool(boundary_layers))
    bound = policy_weights(policy, weights)
    check_layer_options(boundary_layers, bl_thickness, bl_growth, bl_on)
    dom = _domain.load(domain)
    embedded = _embed.resolve(dom.constraints + tuple(
        _embed.parse(embed, len(dom.constraints))), dom.regions)
    t0 = time.perf_counter()
    sizing = resolve(size, dom, elements_per_turn=elements_per_turn, gradation=gradation,
                     hold_size=hold_size)
    size = sizing.size
    tolerance = Tolerance.parse(boundary_tolerance)
    center, scale = _domain.unit_frame(dom.bounds)
    segments = input_segments(dom)
    chord_points: set[int] = set()
    for attempt in range(_PIN_ROUNDS):
        fallbacks: dict[str, int] = {}
        types: dict[str, int] = {}
        # a region whose boundary passes a point twice is meshed as simple pieces sharing
        # chords; so is one with embedded curves, cut along them (quadfront._cuts)
        pieces, piece_region, keep, to_pin, chords = _pieces(dom, embedded, size, chord_points)
        # fine spots inside a region get fronts of their own (fronts only coarsen)
        pieces, piece_region, core, flat = cut_bands(pieces, piece_region,
                                                     sizing.for_pieces(piece_region))
        piece_sizing = sizing.for_pieces(piece_region, [p.size for p in pieces.regions])
        piece_sizing.core, piece_sizing.flat = core, flat
        seeds = seed(pieces, piece_sizing, max_elements=max_elements,
                     boundary_tolerance=tolerance, keep_vertices=keep_vertices, keep=keep)
        seeds.boundary_tag = boundary_tags(seeds.boundary_tag, seeds.loops, seeds.points, dom,
                                           piece_region)
        points, quads, region, parent_edge = _mesh_regions(seeds, center, scale, piece_sizing,
                                                           bound, fallbacks, types, callback)
        if parent_edge:  # split seed edges: their new vertex goes onto the input boundary
            _place_split_vertices(points, quads, parent_edge, dom, tolerance, size)
        n_fixed = len(seeds.points)
        if to_pin:  # embedded points inside a region: a vertex moved onto each, then held
            from ._pinning import pin

            points, quads, parent_edge, n_fixed, failed = pin(
                points, quads, piece_region[region], n_fixed, to_pin, parent_edge)
            if failed and attempt < _PIN_ROUNDS - 1:
                chord_points |= set(failed)  # cut a chord through each of them instead
                continue
        break
    pm = pipeline.PipelineMesh(points, quads, region, parent_edge, points[:n_fixed].copy(),
                               center, scale, fallbacks, _repatcher(bound))
    pm.compact()
    if smooth and len(pm.quads):
        pipeline.run(pm, cleanup=cleanup)
    points, quads, region = pm.points, pm.quads, pm.region
    internal = chord_edges(seeds.loops, piece_region)
    bedges, btags = _boundary(quads, seeds, pm.parent_edge, internal)
    if not embedded:
        region = piece_region[region]
    layer_info = None
    if boundary_layers:
        # with embedded curves the layers see the pieces, the curves and chords as shared
        # curves between them, which they keep (then dropped from the boundary list again)
        inner = np.array(sorted(internal) if embedded else [], np.int64).reshape(-1, 2)
        points, quads, region, bedges, btags, layer_info = add_layers_to_mesh(
            points, quads, region, np.vstack([bedges, inner]),
            np.concatenate([btags, ["shared"] * len(inner)]), boundary_layers,
            bl_thickness if bl_thickness is not None else size / 10.0, bl_growth, bl_on,
            on_boundary=lambda xy: project(xy, segments))
        bedges, btags = bedges[:len(bedges) - len(inner)], btags[:len(btags) - len(inner)]
        if embedded:
            points = _embed.onto_segments(points, quads, embedded, len(pm.points))
    if embedded:
        region = piece_region[region]
    cedges, ctag = _embed.edges(points, quads, embedded)
    info = _info(policy, size, time.perf_counter() - t0, fallbacks, types, pm)
    if not sizing.uniform:
        info["size_min"] = sizing.h_min
    info["boundary_tolerance"] = str(tolerance)
    info["cleanup"] = cleanup
    info["boundary_distance"] = boundary_distance(points, quads, dom)
    if embedded:
        info.update(constraints=len(embedded), constraint_edges=len(cedges), chords=chords[0],
                    points_on_chords=chords[1], **_embed.quality_near(points, quads, cedges,
                                                                      embedded))
    if layer_info is not None:
        info.update(layer_info)
    m = Mesh(points=points, quads=quads.astype(np.int64, copy=False), region=region,
             boundary_edges=bedges, boundary_tag=btags, info=info, domain=dom, seeds=seeds,
             constraints=embedded, constraint_edges=cedges, constraint_tag=ctag)
    if validate:
        reasons = m.validate()
        if reasons and policy != "rules":
            # the guard's last word on a learned policy: its whole mesh is refused and the
            # rules policy meshes the domain instead (counted; seen only at the float limit,
            # e.g. a domain 1e-6 across at an offset of 1e7)
            m = mesh(domain, sizing.field or size, policy="rules", smooth=smooth,
                     max_elements=max_elements, validate=True, boundary_layers=boundary_layers,
                     bl_thickness=bl_thickness, bl_growth=bl_growth, bl_on=bl_on,
                     cleanup=cleanup, boundary_tolerance=tolerance,
                     keep_vertices=keep_vertices, embed=embedded[len(dom.constraints):],
                     elements_per_turn=elements_per_turn, gradation=gradation)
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


def _pieces(dom, embedded, size, chord_points):
    """(pieces, their regions, seed coordinates to keep, points to pin, chords made): the
    regions cut where they touch themselves and along the embedded curves."""
    if not embedded:
        pieces, owner = split_touching(dom, size)
        return pieces, owner, (), [], (0, 0)
    from ._cuts import cut

    c = cut(dom, embedded, size, chord_points)
    return c.pieces, c.owner, c.keep, c.points, (c.chords, c.on_chords)


def _mesh_regions(seeds, center, scale, sizing: Sizing, bound, fallbacks, types,
                  callback=None):
    """Every region of the seeds meshed by the engine and the closures, in domain
    coordinates: (points (seeds first), quads, region per quad, parent_edge: split boundary
    edge -> its seed edge). ``fallbacks`` and ``types`` are counted into."""
    import shapely

    pts_n = (seeds.points - center) / scale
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
        field = expected = None
        if not sizing.uniform:
            field = sizing.background(r, center, scale)
            poly = shapely.Polygon(seeds.points[loops[0]], [seeds.points[lp] for lp in loops[1:]])
            expected = sizing.count(poly, r)
        newp, quads = _mesh_region(pts_n, sizes_n, loops, sizing.cap(r) / scale, fallbacks,
                                   types, shared, splits, bound, callback,
                                   sizing.spatial_slope, field, expected, sizing.hold)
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
                 edge_splits=None, policy=None, callback=None, grading=0.3, field=None,
                 expected=None, hold=False):
    """Run the engine on one region with the bound ``policy`` (None: the rules); returns
    (new points (normalised), quads on local ids). ``field``: the region's size field in
    normalised coordinates (``Sizing.background``), ``expected`` its estimated quads; ``hold``:
    ``Sizing.hold``."""
    from .engine.advance import advance
    from .engine.front import HOLD_ROWS, ROWS

    ids = np.unique(np.concatenate(loops))
    local = {int(g): i for i, g in enumerate(ids)}
    lp_local = [np.array([local[int(g)] for g in lp], np.int64) for lp in loops]
    P = pts_n[ids]
    sz = sizes_n[ids]
    area = sum(polygon_area(P[lp]) for lp in lp_local)
    med = float(np.median(sz))
    estimate = abs(area) / max(med, 1e-12) ** 2
    if expected is not None:
        estimate = max(estimate, expected)
    expected = int(estimate * 1.5) + len(P)
    cell = 2.0 * med
    boundary = np.ones(len(P), np.int64)
    res = advance(P, lp_local, boundary, expected_quads=expected, cell=cell, seed_size=sz,
                  max_size=size_n, policy=policy or policy_weights("rules"), callback=callback,
                  grading=grading, background=field, rows=HOLD_ROWS if hold else ROWS)
    for k, v in res.fallbacks.items():
        fallbacks[k] = fallbacks.get(k, 0) + v
    for k, v in res.type_counts.items():
        types[k] = types.get(k, 0) + v
    points, quads = res.points, res.quads
    if res.remaining:
        from .engine.local_close import close_all

        bnd = np.concatenate([boundary, np.zeros(len(points) - len(P), np.int64)])
        try:
            points, quads, _ = close_all(points, quads, res.remaining, bnd, size_n, fallbacks,
                                         policy=_repatcher(policy))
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