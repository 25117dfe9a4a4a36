"""`add_layers`: boundary layers split into an existing all-quad mesh, attempt after attempt.

Each layered boundary vertex gets stacks of ``N`` layer vertices ("rays", `rays`) on the mesh
edges leaving it into the interior, generated once per edge so that neighbouring quads,
whatever their region, stay conformal; each quad touching the boundary is then split by its
templates (`templates`). Every new quad is checked strictly convex and counter-clockwise; where
one is not, the rays there are straightened back onto their edges and the stacks thinned until
it is, and if that fails the chain is shortened there (or the loop left unlayered) with a
warning (`selection`): the result is never an invalid mesh.
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import MeshingError
from .common import fmt_xy, interior_ep_count, min_sj
from .heights import fitted_stack, graded, layer_heights_report, nominal_heights, thinning_warnings
from .rays import Ray, room_at, rays_at
from .selection import Selection
from .templates import Splitter, Unsupported

_MAX_ROUNDS = 200
_SHRINK = 0.5
_HOPELESS = 0.02


@dataclass
class LayerResult:
    """A mesh with boundary layers, and what was measured and given up on the way.

    ``first_heights`` holds the measured first-layer height per layered boundary edge of the
    output (``boundary_edges``); ``first_height`` and ``growth`` are the medians along the
    boundary (``growth`` is nan with one layer). ``edge_splits`` maps each input boundary edge
    ``(a, b)`` that got new vertices on it (templates (d) and layer ends) to those vertex ids in
    order from ``a`` to ``b``. ``template_counts`` counts template applications.
    """

    points: np.ndarray
    quads: np.ndarray
    region: np.ndarray
    eps_added: int
    warnings: list[str]
    first_heights: np.ndarray
    first_height: float
    growth: float
    n_layers: int
    boundary_edges: np.ndarray
    edge_splits: dict[tuple[int, int], list[int]] = field(default_factory=dict)
    template_counts: dict[str, int] = field(default_factory=dict)

    def report(self) -> dict[str, Any]:
        """The layer fields of the quality report."""
        return {
            "layers": self.n_layers,
            "layer_first_height": self.first_height,
            "layer_growth": self.growth,
            "layer_eps_added": self.eps_added,
            "layer_templates": dict(self.template_counts),
            "layer_warnings": len(self.warnings),
        }


def add_layers(
    points: np.ndarray,
    quads: np.ndarray,
    boundary_edges: np.ndarray,
    *,
    n_layers: int,
    thickness: float,
    growth: float = 1.2,
    region: np.ndarray | None = None,
    boundary_on_curve: Callable[[np.ndarray], np.ndarray] | None = None,
) -> LayerResult:
    """Insert ``n_layers`` boundary layers along ``boundary_edges`` with the paper's templates.

    ``thickness`` is the first layer's height ``T`` (domain units) and ``growth`` the ratio
    ``G`` between consecutive layers toward the interior. ``boundary_edges`` ``(k, 2)`` are mesh
    boundary edges (closed loops, or chains ending anywhere on the boundary), oriented with the
    domain on their left (a reversed edge is accepted). Vertices inserted on the boundary lie on
    its polyline, or where ``boundary_on_curve`` maps them (``(j, 2) -> (j, 2)``, e.g. the
    nearest point of the true curve). ``region`` ``(m,)`` is carried to the split quads.

    Raises `MeshingError` on bad input (an edge that is not a boundary edge, a quad near the
    boundary that is not strictly convex and CCW) or when no layer can be inserted anywhere;
    where layers had to be thinned or left out, ``warnings`` says where.
    """
    pts = np.asarray(points, dtype=np.float64)
    qs = np.asarray(quads)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.isfinite(pts).all():
        raise MeshingError(f"points must be a finite (n, 2) array, got shape {pts.shape}")
    if qs.ndim != 2 or qs.shape[1] != 4 or (qs.size and not np.issubdtype(qs.dtype, np.integer)):
        raise MeshingError(f"quads must be an (m, 4) integer array, got shape {qs.shape}")
    qs = qs.astype(np.int64)
    if qs.size and (qs.min() < 0 or qs.max() >= len(pts)):
        raise MeshingError(f"quads refer to vertices outside the {len(pts)} points")
    edges = np.asarray(boundary_edges)
    if edges.size == 0:
        edges = np.empty((0, 2), dtype=np.int64)
    if edges.ndim != 2 or edges.shape[1] != 2 or not np.issubdtype(edges.dtype, np.integer):
        raise MeshingError(f"boundary_edges must be a (k, 2) integer array, got {edges.shape}")
    if isinstance(n_layers, bool) or int(n_layers) != n_layers or n_layers < 0:
        raise MeshingError(f"n_layers must be a whole number >= 0, got {n_layers!r}")
    n_layers = int(n_layers)
    if not (math.isfinite(thickness) and thickness > 0):
        raise MeshingError(f"thickness must be a positive number, got {thickness!r}")
    if not (math.isfinite(growth) and growth > 0):
        raise MeshingError(f"growth must be a positive number, got {growth!r}")
    if region is None:
        reg = np.zeros(len(qs), dtype=np.int32)
    else:
        reg = np.asarray(region)
        if reg.shape != (len(qs),):
            raise MeshingError(f"region must have one entry per quad ({len(qs)}), "
                               f"got shape {reg.shape}")
    if n_layers == 0 or len(edges) == 0:
        return _result(pts, qs, reg, 0, [], np.empty((0, 2), np.int64), {}, {},
                       n_layers if len(edges) else 0)
    return _Layering(pts, qs, edges.astype(np.int64), n_layers, float(thickness),
                     float(growth), boundary_on_curve).run(reg)


def _result(pts: np.ndarray, qs: np.ndarray, reg: np.ndarray, eps_added: int,
            warnings: list[str], layered: np.ndarray, splits: dict, counts: dict,
            n_layers: int) -> LayerResult:
    rep = layer_heights_report(pts, qs, layered, n_layers) if len(layered) else None
    return LayerResult(
        points=pts, quads=qs, region=reg, eps_added=eps_added, warnings=warnings,
        first_heights=rep["first_heights"] if rep else np.empty(0),
        first_height=rep["first_height_median"] if rep else float("nan"),
        growth=rep["growth_median"] if rep else float("nan"),
        n_layers=n_layers, boundary_edges=layered, edge_splits=splits,
        template_counts=counts,
    )


@dataclass
class _Build:
    """One attempt: the output arrays and the cells that failed the convexity check."""

    points: np.ndarray
    quads: np.ndarray
    parent: np.ndarray
    bad: np.ndarray
    counts: dict[str, int]
    splits: dict[tuple[int, int], list[int]]
    thinned: dict[int, tuple[float, float, float]]


class _Layering:
    """One `add_layers` call: the selection (topology) once, then attempts until valid."""

    def __init__(self, pts: np.ndarray, qs: np.ndarray, edges: np.ndarray, n_layers: int,
                 thickness: float, growth: float,
                 curve: Callable[[np.ndarray], np.ndarray] | None) -> None:
        self.N, self.T, self.G, self.curve = n_layers, thickness, growth, curve
        self.nominal = nominal_heights(n_layers, thickness, growth)
        self.sel = Selection(pts, qs, edges)

    def run(self, reg: np.ndarray) -> LayerResult:
        """Build, check every new quad, straighten and thin the stacks where one fails; where
        that does not help, end the layers earlier (a chain end) or leave the loop out."""
        sel = self.sel
        straight: dict[int, float] = {}
        scale: dict[int, float] = {}
        for _ in range(_MAX_ROUNDS):
            if not sel.edges:
                raise MeshingError("no boundary layer could be inserted anywhere: "
                                   + "; ".join(sel.warnings))
            try:
                b = self.build(straight, scale)
            except Unsupported as err:
                c = sel.qs[err.quad]
                sel.give_up(set(c.tolist()) & sel.active,
                            f"no template fits the quad near {fmt_xy(sel.pts[c].mean(0))}")
                continue
            if b.bad.size == 0:
                return self._finish(b, reg)
            hopeless = set()
            for v in set(sel.qs[b.bad].ravel().tolist()) & sel.active:
                straight[v] = 1.0
                scale[v] = scale.get(v, 1.0) * _SHRINK
                if scale[v] < _HOPELESS:
                    hopeless.add(v)
            if hopeless:
                sel.give_up(hopeless, "every stack tried there inverted a quad")
                for v in hopeless:
                    scale.pop(v, None)
        raise MeshingError(f"boundary layers: no valid split found in {_MAX_ROUNDS} rounds; "
                           + "; ".join(sel.warnings))

    def _finish(self, b: _Build, reg: np.ndarray) -> LayerResult:
        sel = self.sel
        layered = []
        for a, c in sorted(sel.edges):
            chain = [a, *b.splits.get((a, c), []), c]
            layered.extend(itertools.pairwise(chain))
        layered_arr = np.array(layered, dtype=np.int64).reshape(-1, 2)
        sel.warnings.extend(thinning_warnings(b.thinned, sel.edges, sel.pts, self.T,
                                              self.nominal, self.N))
        eps = (interior_ep_count(b.quads, len(b.points))
               - interior_ep_count(sel.qs, len(sel.pts)))
        return _result(b.points, b.quads, reg[b.parent], eps, sel.warnings, layered_arr,
                       b.splits, b.counts, self.N)

    def build(self, straight: dict[int, float], scale: dict[int, float]) -> _Build:
        """One attempt, with the rays of each vertex straightened by ``straight`` and its
        room scaled by ``scale``: the split mesh and the quads whose cells failed."""
        sel = self.sel
        active = sorted(sel.active)
        rays = {a: rays_at(sel, a, straight.get(a, 0.0)) for a in active}
        room = {a: room_at(sel, a, rays, sel.active) * scale.get(a, 1.0) for a in active}
        room = graded(room, sel.edges)
        H: dict[int, np.ndarray] = {}
        thinned = {}
        for a in active:
            H[a], info = fitted_stack(room[a], self.nominal, self.N, self.T, self.G)
            if info is not None:
                thinned[a] = info
        sp = Splitter(sel, self.N, H)
        raypts = self._ray_points(sp, active, rays)
        cells, parent, counts, done = self._split_quads(sp, active, raypts)
        xy = np.array(sp.xy, dtype=np.float64).reshape(-1, 2)
        points = np.concatenate([sel.pts, xy])
        if self.curve is not None and sp.boundary_new:
            ids = np.array(sp.boundary_new)
            points[ids] = np.asarray(self.curve(points[ids].copy()), dtype=np.float64)
        new = np.array(cells, dtype=np.int64).reshape(-1, 4)
        keep = np.setdiff1d(np.arange(len(sel.qs)), np.array(sorted(done), dtype=np.int64))
        quads = np.concatenate([sel.qs[keep], new])
        par = np.concatenate([keep, np.array(parent, dtype=np.int64)])
        parent_arr = np.array(parent, dtype=np.int64)
        sj = min_sj(points[new]) if len(new) else np.empty(0)
        bad = parent_arr[sj <= sel.limit[parent_arr]]
        return _Build(points, quads, par, np.unique(bad), counts, sp.splits, thinned)

    def _ray_points(self, sp: Splitter, active: list[int], rays: dict[int, list[Ray]]
                    ) -> dict[tuple[int, int], list[int]]:
        """The layer vertices of every ray, per mesh edge ``(a, w)`` they lie on (nearest
        ``a`` first)."""
        raypts: dict[tuple[int, int], list[int]] = {}
        for a in active:
            pa = self.sel.pts[a]
            H = sp.H[a]
            for r in rays[a]:
                ids = [sp.add(pa + (H[i] * r.s) * r.u, owner=a) for i in range(1, self.N + 1)]
                if r.on_boundary:
                    sp.boundary_new.extend(ids)
                for w in r.ws:
                    raypts[(a, w)] = ids
        return raypts

    def _split_quads(self, sp: Splitter, active: list[int],
                     raypts: dict[tuple[int, int], list[int]]
                     ) -> tuple[list[tuple[int, int, int, int]], list[int], dict[str, int], set]:
        """Every quad around a layered vertex split by its templates: the cells, the input
        quad of each, the template counts and the quads split."""
        sel = self.sel
        cells: list[tuple[int, int, int, int]] = []
        parent: list[int] = []
        counts = {"a": 0, "b": 0, "b_merged": 0, "c": 0, "d": 0}
        done = set()
        for a in active:
            for q in sel.fans[a].quads:
                if q in done:
                    continue
                done.add(q)
                c = sel.qs[q].tolist()
                sides = [raypts.get((c[j], c[(j + 1) % 4]), [])
                         + raypts.get((c[(j + 1) % 4], c[j]), [])[::-1] for j in range(4)]
                sflag = [(c[j], c[(j + 1) % 4]) in sel.edges for j in range(4)]
                for j in range(4):
                    e = (c[j], c[(j + 1) % 4])
                    if sides[j] and (e[1], e[0]) not in sel.dedge:
                        sp.splits[e] = list(sides[j])
                for cell in sp.split(q, c, sides, sflag, counts):
                    cells.append(cell)
                    parent.append(q)
        return cells, parent, counts, done
