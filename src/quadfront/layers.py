"""Boundary layers by splitting the quads along chosen boundaries (paper §3.1, Fig. 7).

The paper's four split templates, applied to an existing all-quad mesh:

- **(a)** a quad with one edge on the boundary splits into layer cells stacked on that edge
  (two quads for one layer);
- **(b)** a quad touching the boundary at one vertex only splits into a corner cell and two
  strips per layer, and two quads for the rest (three quads for one layer); its innermost
  corner vertex is a valence-3 EP (and the diagonal raises the opposite vertex's valence);
- **(c)** a quad with two adjacent edges on the boundary splits along its corner diagonal
  (three quads for one layer), adding one valence-3 EP;
- **(d)** the same quad with new vertices inserted on both boundary edges (four quads for one
  layer), adding no EP; it is preferred to (c) wherever it keeps quality.

The paper repeats the split once per layer; here the whole stack of ``N`` layers is inserted at
once, with the topology of ``N`` repeated splits and every layer placed exactly: the layer lines
sit at cumulative heights ``T, T + T G, T + T G + T G^2, ...`` above the boundary.

Each layered boundary vertex gets stacks of ``N`` layer vertices ("rays") on the mesh edges
leaving it into the interior, generated once per edge so that neighbouring quads, whatever their
region, stay conformal; each quad touching the boundary is then split by its templates, one
boundary feature at a time. Rays lean toward the averaged inward normal. Where the boundary is
nearly straight, all the interior edges of a vertex share one ray and the quads between them
only have their corner moved up the stack (merged (b): one EP instead of two per (b)); sliver
quads at sharper corners are merged the same way rather than split. Where a selected chain
ends, its layers run into the unselected boundary (new vertices on its polyline).

Before the split, `make_room` (called by `meshing.mesh`) leaves room where the first row of
quads is too thin for the whole stack (small curvature-refined holes, many layers): around such
a closed loop it replaces the nearby quads by a band of one quad per boundary edge, thick enough
for the stack, and the advancing front meshes between the band and the rest; the boundary keeps
its seeds. A loop where that cannot be done validly and about as well keeps its quads (a note
says why). Where the quads are still too thin for the stack it is thinned, the growth first and then the first
height, and a warning names the place (a layer cannot stop in the middle of a loop without
breaking conformity, so the count is kept). Every new quad is checked strictly convex and
counter-clockwise; where one is not, the rays there are straightened back onto their edges and
the stacks thinned until it is, and if that fails the chain is shortened there (or the loop left
unlayered) with a warning: the result is never an invalid mesh.

Conventions follow `docs/internals.md`: points ``(n, 2)`` float64, quads ``(m, 4)`` int64 CCW.
A selected boundary edge ``(a, b)`` is oriented as in its quad (the domain on its left).
"""
from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import MeshingError

__all__ = ["LayerResult", "RoomResult", "add_layers", "layer_heights_report", "make_room",
           "stack_height"]

#: The stack may use at most this fraction of the room along a ray (of half the edge when both
#: ends of the edge carry a stack).
ROOM_FRACTION = 0.7
#: Stack heights of neighbouring boundary vertices differ by at most this factor.
GRADING = 1.5
#: Every corner of a split quad has a scaled Jacobian above this, or above half its input
#: quad's worst when that is smaller (strictly convex and counter-clockwise either way).
MIN_SCALED_JACOBIAN = 1e-3
#: Where the domain's inner angle at a boundary vertex is at most this, all its interior edges
#: share one stack (merged template (b): one EP of valence 3 + k instead of two per (b) quad:
#: (b)'s valence-3 vertex and its raised opposite vertex); sharper reflex corners get (b).
MERGE_MAX_ANGLE = math.radians(250.0)
#: A quad narrower than this at a boundary vertex is not split by template (b): the stacks on
#: its two sides merge (its corner moves up the stack), within groups spanning twice this.
MERGE_SLIVER = math.radians(30.0)
#: Template (d) is used instead of (c) unless its worst scaled Jacobian is below this fraction
#: of (c)'s: (d) adds no EP, (c) adds one.
D_OVER_C = 0.75

# A ray turns from its mesh edge toward the boundary normal by at most this fraction of the
# angle of the quad it turns into: more into a template-(a) quad, less into or away from a (b).
_TURN_A = 0.45
_TURN_B = 0.2
_MAX_ROUNDS = 200
_SHRINK = 0.5
_HOPELESS = 0.02
# template (b): how far its corner vertices reach, as a fraction of the parallelogram's diagonal
_B_REACH = (1.0, 0.8, 0.65)
# a chain end whose single quad opens wider than this cannot end the layers (degenerate cell)
_MAX_END_ANGLE = math.radians(150.0)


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


def stack_height(n_layers: int, thickness: float, growth: float) -> float:
    """Total height ``T (G^N - 1) / (G - 1)`` of ``N`` layers (``N T`` when ``G`` is 1)."""
    if abs(growth - 1.0) < 1e-12:
        return n_layers * thickness
    return thickness * (growth ** n_layers - 1.0) / (growth - 1.0)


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


def layer_heights_report(
    points: np.ndarray, quads: np.ndarray, boundary_edges: np.ndarray, n_layers: int
) -> dict[str, Any]:
    """Measured layer heights: walk ``n_layers`` quads inward from every boundary edge.

    The height of a layer cell is the mean distance of its two far vertices from the line of
    its near edge; ``first_heights`` lists the first cell's per edge (in ``boundary_edges``
    order), ``growth`` holds every ratio of consecutive heights. Medians summarise both.
    """
    pts = np.asarray(points, dtype=np.float64)
    qs = np.asarray(quads, dtype=np.int64).reshape(-1, 4)
    edges = np.asarray(boundary_edges, dtype=np.int64).reshape(-1, 2)
    n = len(pts)
    keys = (qs * n + np.roll(qs, -1, axis=1)).ravel()
    order = np.argsort(keys, kind="stable")
    skeys = keys[order]

    def find(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        k = a * n + b
        i = np.searchsorted(skeys, k)
        i = np.minimum(i, len(skeys) - 1)
        hit = skeys[i] == k
        return np.where(hit, order[i], -1)

    a, b = edges[:, 0].copy(), edges[:, 1].copy()
    heights = np.full((max(n_layers, 1), len(edges)), np.nan)
    alive = np.ones(len(edges), dtype=bool)
    for layer in range(max(n_layers, 1)):
        slot = np.where(alive, find(a, b), -1)
        alive &= slot >= 0
        if not alive.any():
            break
        q, j = slot[alive] // 4, slot[alive] % 4
        c = qs[q, (j + 2) % 4]
        d = qs[q, (j + 3) % 4]
        pa = pts[a[alive]]
        e = pts[b[alive]] - pa
        ln = np.hypot(e[:, 0], e[:, 1])
        ln[ln == 0] = np.nan
        rc, rd = pts[c] - pa, pts[d] - pa
        heights[layer, alive] = 0.5 * ((e[:, 0] * rc[:, 1] - e[:, 1] * rc[:, 0])
                                       + (e[:, 0] * rd[:, 1] - e[:, 1] * rd[:, 0])) / ln
        na, nb = a.copy(), b.copy()
        na[alive], nb[alive] = d, c
        a, b = na, nb
    first = heights[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = heights[1:] / heights[:-1]
    ratios = ratios[np.isfinite(ratios)]
    ok = first[np.isfinite(first)]
    return {
        "first_heights": first,
        "first_height_median": float(np.median(ok)) if ok.size else float("nan"),
        "first_height_min": float(ok.min()) if ok.size else float("nan"),
        "first_height_max": float(ok.max()) if ok.size else float("nan"),
        "growth": ratios,
        "growth_median": float(np.median(ratios)) if ratios.size else float("nan"),
        "n_edges": len(edges),
    }


# ---------------------------------------------------------------------------------------------
# result helpers
# ---------------------------------------------------------------------------------------------


def _interior_ep_count(quads: np.ndarray, n: int) -> int:
    """Interior vertices of valence other than 4 (the DESIGN.md EP definition)."""
    if len(quads) == 0:
        return 0
    val, bnd = _valence(quads, n)
    return int(np.count_nonzero((val > 0) & ~bnd & (val != 4)))


def _valence(quads: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Valence per vertex and whether it lies on the mesh boundary."""
    a = quads.ravel()
    b = np.roll(quads, -1, axis=1).ravel()
    uniq, counts = np.unique(np.minimum(a, b) * n + np.maximum(a, b), return_counts=True)
    e0, e1 = uniq // n, uniq % n
    val = np.bincount(e0, minlength=n) + np.bincount(e1, minlength=n)
    bnd = np.zeros(n, dtype=bool)
    bnd[e0[counts == 1]] = True
    bnd[e1[counts == 1]] = True
    return val, bnd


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


def _xy(p: Iterable[float]) -> str:
    x, y = p
    return f"({x:.6g}, {y:.6g})"


# ---------------------------------------------------------------------------------------------
# the layering
# ---------------------------------------------------------------------------------------------


class _Unsupported(Exception):
    """A quad whose boundary pattern no template covers (the layers give way there)."""

    def __init__(self, quad: int) -> None:
        super().__init__(quad)
        self.quad = quad


@dataclass
class _Fan:
    """The quads around boundary vertex ``a``, counter-clockwise from its outgoing boundary edge.

    ``spokes`` are the far ends of the edges at ``a`` in the same order: ``n`` (outgoing
    boundary edge), the interior edges ``d_1 .. d_k``, ``p`` (incoming boundary edge).
    ``angles[j]`` is the angle from ``a -> n`` to the spoke ``j``; the last is the domain's
    inner angle at ``a``.
    """

    quads: list[int]
    spokes: list[int]
    angles: np.ndarray
    e0: np.ndarray


@dataclass
class _Ray:
    """One stack of layer vertices from ``a``, at ``a + H_i * s * u``, on the edges from ``a``
    to each of ``ws`` (several for a merged template (b)); ``turns`` are the angles between
    ``u`` and those edges."""

    ws: tuple[int, ...]
    u: np.ndarray
    s: float
    on_boundary: bool
    turns: tuple[float, ...]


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


def _rot(u: np.ndarray, phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    """Counter-clockwise angle from u to v in (-pi, pi]."""
    return math.atan2(u[0] * v[1] - u[1] * v[0], u[0] * v[0] + u[1] * v[1])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / math.hypot(v[0], v[1])


def _min_sj(xy: np.ndarray) -> np.ndarray:
    """Worst corner scaled Jacobian per quad, ``xy`` ``(m, 4, 2)``."""
    e = np.roll(xy, -1, axis=1) - xy               # e[i] = p[i+1] - p[i]
    f = np.roll(e, 1, axis=1)                      # p[i] - p[i-1]
    cross = f[..., 0] * e[..., 1] - f[..., 1] * e[..., 0]
    ln = np.hypot(e[..., 0], e[..., 1])
    denom = ln * np.roll(ln, 1, axis=1)
    sj = np.where(denom > 0, cross / np.where(denom > 0, denom, 1.0), -1.0)
    return sj.min(axis=1)


class _Layering:
    """State of one `add_layers` call: topology once, then geometry attempts until valid."""

    def __init__(self, pts: np.ndarray, qs: np.ndarray, edges: np.ndarray, n_layers: int,
                 thickness: float, growth: float,
                 curve: Callable[[np.ndarray], np.ndarray] | None) -> None:
        self.pts, self.qs, self.N = pts, qs, n_layers
        self._pts_list = pts.tolist()
        self.T, self.G, self.curve = thickness, growth, curve
        self.warnings: list[str] = []
        cum = np.cumsum(thickness * growth ** np.arange(n_layers))
        self.nominal = np.concatenate([[0.0], cum])

        verts = np.unique(edges)
        touched = np.flatnonzero(np.isin(qs, verts).any(axis=1))
        self.touched = touched
        self.dedge: dict[tuple[int, int], tuple[int, int]] = {}
        for q in touched.tolist():
            c = qs[q].tolist()
            for j in range(4):
                self.dedge[(c[j], c[(j + 1) % 4])] = (q, j)
        self._check_input_quads(touched)
        self._outgoing = self._outgoing_boundary_edges()

        sel: set[tuple[int, int]] = set()
        for a, b in edges.tolist():
            if a == b:
                raise MeshingError(f"boundary edge ({a}, {b}) joins a vertex to itself")
            fwd, back = (a, b) in self.dedge, (b, a) in self.dedge
            if fwd and back:
                raise MeshingError(
                    f"edge ({a}, {b}) from {_xy(pts[a])} to {_xy(pts[b])} is shared by two "
                    "quads (a curve between regions?): layers go on outer or hole boundaries "
                    "only")
            if not (fwd or back):
                raise MeshingError(f"({a}, {b}) from {_xy(pts[a])} to {_xy(pts[b])} is not an "
                                   "edge of the mesh")
            sel.add((a, b) if fwd else (b, a))
        self.sel = sel
        self._active: set[int] | None = None
        self.fans: dict[int, _Fan] = {v: self._fan(v) for v in np.unique(
            np.array(sorted(sel))).tolist()}
        self._drop_unsupported_patterns()

    # --- the attempts ---------------------------------------------------------------------------

    def run(self, reg: np.ndarray) -> LayerResult:
        """Build, check every new quad, straighten and thin the stacks where one fails; where
        that does not help, end the layers earlier (a chain end) or leave the loop out."""
        straight: dict[int, float] = {}
        scale: dict[int, float] = {}
        for _ in range(_MAX_ROUNDS):
            if not self.sel:
                raise MeshingError("no boundary layer could be inserted anywhere: "
                                   + "; ".join(self.warnings))
            try:
                b = self.build(straight, scale)
            except _Unsupported as err:
                c = self.qs[err.quad]
                self._give_up(set(c.tolist()) & self.active,
                              f"no template fits the quad near {_xy(self.pts[c].mean(0))}")
                continue
            if b.bad.size == 0:
                return self._finish(b, reg)
            hopeless = set()
            for v in set(self.qs[b.bad].ravel().tolist()) & self.active:
                straight[v] = 1.0
                scale[v] = scale.get(v, 1.0) * _SHRINK
                if scale[v] < _HOPELESS:
                    hopeless.add(v)
            if hopeless:
                self._give_up(hopeless, "every stack tried there inverted a quad")
                for v in hopeless:
                    scale.pop(v, None)
        raise MeshingError(f"boundary layers: no valid split found in {_MAX_ROUNDS} rounds; "
                           + "; ".join(self.warnings))

    def _give_up(self, where: set[int], why: str) -> None:
        """Stop the layers one edge earlier at the chain ends among ``where``; leave the loops
        through the other vertices unlayered."""
        ends = {v for v in where if self._out_sel(v) != self._in_sel(v)}
        for v in sorted(ends):
            fan = self.fans[v]
            edge = (v, fan.spokes[0]) if self._out_sel(v) else (fan.spokes[-1], v)
            if edge in self.sel:
                self._deselect(edge, why)
        if where - ends:
            self._drop_loops(where - ends, why)
        self._drop_unsupported_patterns()

    def _drop_loops(self, seeds: set[int], why: str) -> None:
        """Leave the whole layered loops (or chains) through ``seeds`` unlayered."""
        chain = self._chains(seeds)
        edges = [e for e in self.sel if e[0] in chain]
        for e in edges:
            self.sel.discard(e)
        self._active = None
        if edges:
            where = min(seeds)
            self.warnings.append(
                f"no layers on the {len(edges)} boundary edges of the loop through "
                f"{_xy(self.pts[where])}: {why}")

    def _finish(self, b: _Build, reg: np.ndarray) -> LayerResult:
        layered = []
        for a, c in sorted(self.sel):
            chain = [a, *b.splits.get((a, c), []), c]
            layered.extend(itertools.pairwise(chain))
        layered_arr = np.array(layered, dtype=np.int64).reshape(-1, 2)
        self.warnings.extend(self._thinning_warnings(b.thinned))
        eps = (_interior_ep_count(b.quads, len(b.points))
               - _interior_ep_count(self.qs, len(self.pts)))
        return _result(b.points, b.quads, reg[b.parent], eps, self.warnings, layered_arr,
                       b.splits, b.counts, self.N)

    def _thinning_warnings(self, thinned: dict[int, tuple[float, float, float]]) -> list[str]:
        """One line per run of boundary vertices where the stack had to be thinned."""
        if not thinned:
            return []
        nbr: dict[int, list[int]] = {}
        for a, c in self.sel:
            if a in thinned and c in thinned:
                nbr.setdefault(a, []).append(c)
                nbr.setdefault(c, []).append(a)
        seen: set[int] = set()
        lines = []
        for v0 in sorted(thinned):
            if v0 in seen:
                continue
            group, todo = [v0], [v0]
            seen.add(v0)
            while todo:
                for w in nbr.get(todo.pop(), ()):
                    if w not in seen:
                        seen.add(w)
                        group.append(w)
                        todo.append(w)
            worst = min(group, key=lambda v: thinned[v][0])
            room, first, g = thinned[worst]
            if first < self.T * (1.0 - 1e-9):
                how = f"first height lowered to {first:.3g}"
            else:
                how = f"first height kept, growth lowered to {g:.3g}"
            lines.append(
                f"layers thinned at {len(group)} boundary vertices near {_xy(self.pts[worst])}: "
                f"room for a stack of {room:.3g} of the {self.nominal[-1]:.3g} asked for "
                f"{self.N} layers; {how}")
        return lines

    # --- topology -----------------------------------------------------------------------------

    def _check_input_quads(self, touched: np.ndarray) -> None:
        """Refuse inverted or degenerate quads near the boundary; note how good each is (a
        split cell must reach `MIN_SCALED_JACOBIAN`, or half its quad's own if that is less)."""
        sj = _min_sj(self.pts[self.qs[touched]])
        self.limit = np.full(len(self.qs), MIN_SCALED_JACOBIAN)
        self.limit[touched] = np.minimum(MIN_SCALED_JACOBIAN, 0.5 * sj)
        bad = np.flatnonzero(sj <= 1e-12)
        if bad.size:
            q = int(touched[bad[0]])
            raise MeshingError(
                f"input quad {q} near {_xy(self.pts[self.qs[q]].mean(axis=0))} is not strictly "
                f"convex and counter-clockwise (scaled Jacobian {sj[bad[0]]:.3g}); "
                "layers need a valid mesh")

    def _fan(self, a: int) -> _Fan:
        """The fan of quads around boundary vertex ``a`` (a walk across its interior edges)."""
        n = self._outgoing.get(a)
        if n is None:
            raise MeshingError(f"boundary vertex {a} at {_xy(self.pts[a])} has more than one "
                               "outgoing boundary edge (a pinched boundary); layers need a "
                               "manifold boundary")
        q, j = self.dedge[(a, n)]
        quads, spokes, angles = [], [n], [0.0]
        pa = self.pts[a]
        for _ in range(len(self.dedge) + 1):
            c = self.qs[q]
            nb, pv = c[(j + 1) % 4], c[(j + 3) % 4]
            quads.append(q)
            spokes.append(int(pv))
            angles.append(angles[-1] + _angle(self.pts[nb] - pa, self.pts[pv] - pa))
            if (a, int(pv)) not in self.dedge:
                break
            q, j = self.dedge[(a, int(pv))]
        return _Fan(quads, spokes, np.array(angles), _unit(self.pts[n] - pa))

    def _outgoing_boundary_edges(self) -> dict[int, int]:
        """``a -> n`` for every boundary edge ``(a, n)`` near the selection (a vertex with two
        outgoing boundary edges, a pinch, is left out)."""
        out: dict[int, int] = {}
        for (u, w) in self.dedge:
            if (w, u) not in self.dedge:
                out[u] = -1 if u in out else w
        return {u: w for u, w in out.items() if w >= 0}

    @property
    def active(self) -> set[int]:
        """The layered boundary vertices: endpoints of the selected edges."""
        if self._active is None:
            self._active = {v for e in self.sel for v in e}
        return self._active

    def _out_sel(self, a: int) -> bool:
        return (a, self.fans[a].spokes[0]) in self.sel

    def _in_sel(self, a: int) -> bool:
        return (self.fans[a].spokes[-1], a) in self.sel

    def _deselect(self, edge: tuple[int, int], why: str) -> None:
        self.sel.discard(edge)
        self._active = None
        a, b = edge
        self.warnings.append(
            f"no layers on the boundary edge from {_xy(self.pts[a])} to {_xy(self.pts[b])}: "
            + why)

    def _drop_unsupported_patterns(self) -> None:
        """Leave out edges no template can layer: quads with three or four selected edges, and
        layer ends in a single quad that opens almost flat (its end cell would degenerate)."""
        changed = True
        while changed:
            changed = False
            for q in self.touched.tolist():
                c = self.qs[q].tolist()
                s = [(c[j], c[(j + 1) % 4]) in self.sel for j in range(4)]
                if sum(s) >= 3:
                    j = next(j for j in range(4) if s[j] and s[j - 1] and s[(j + 1) % 4])
                    self._deselect((c[j], c[(j + 1) % 4]),
                                   "its quad has three or more edges on the layered boundary")
                    changed = True
            for a in sorted(self.active):
                fan = self.fans[a]
                o, i = self._out_sel(a), self._in_sel(a)
                if len(fan.quads) == 1 and o != i and fan.angles[-1] > _MAX_END_ANGLE:
                    edge = (a, fan.spokes[0]) if o else (fan.spokes[-1], a)
                    self._deselect(edge, "the layers cannot end there (the boundary is almost "
                                   "straight and one quad holds the corner)")
                    changed = True

    def _chains(self, seeds: Iterable[int]) -> set[int]:
        """All layered vertices connected to ``seeds`` along selected edges."""
        nbr: dict[int, list[int]] = {}
        for a, b in self.sel:
            nbr.setdefault(a, []).append(b)
            nbr.setdefault(b, []).append(a)
        seen = {v for v in seeds if v in nbr}
        todo = list(seen)
        while todo:
            v = todo.pop()
            for w in nbr[v]:
                if w not in seen:
                    seen.add(w)
                    todo.append(w)
        return seen

    # --- geometry of the stacks ---------------------------------------------------------------

    def _groups(self, a: int) -> list[list[int]]:
        """The interior edges of ``a`` (fan indices ``1 .. k``) grouped into shared stacks.

        Near a straight boundary all of them share one stack (merged (b)): the quads between
        them keep their shape and only their corner moves up the stack, adding one EP in all
        instead of template (b)'s two per quad. At sharper corners each edge gets its own stack
        and template (b) wraps the layers around the corner, except across sliver quads, which
        are merged with their neighbours (no sliver is split further)."""
        fan = self.fans[a]
        phi = fan.angles
        k = len(fan.quads) - 1
        if k == 0:
            return []
        if self._out_sel(a) and self._in_sel(a) and phi[-1] <= MERGE_MAX_ANGLE:
            return [list(range(1, k + 1))]
        groups = [[1]]
        for j in range(1, k):
            thin = phi[j + 1] - phi[j] < MERGE_SLIVER
            if thin and phi[j + 1] - phi[groups[-1][0]] <= 2.0 * MERGE_SLIVER:
                groups[-1].append(j + 1)
            else:
                groups.append([j + 1])
        return groups

    def _rays(self, a: int, straight: float) -> list[_Ray]:
        """The rays of ``a``: one per group of interior edges, and one on the boundary edge
        where a layered chain ends. A ray leans from its edges toward the boundary normal (the
        bisector when it serves both boundary edges); ``straight`` in [0, 1] blends it back to
        its edge (the middle of its edges)."""
        fan = self.fans[a]
        phi = fan.angles
        k = len(fan.quads) - 1
        theta = phi[-1]
        out_sel, in_sel = self._out_sel(a), self._in_sel(a)
        pa = self.pts[a]
        rays = []
        for group in self._groups(a):
            first, last = group[0], group[-1]
            lo_a = first == 1 and out_sel
            hi_a = last == k and in_sel
            middle = 0.5 * (phi[first] + phi[last])
            if lo_a and hi_a:
                ideal = 0.5 * theta
            elif lo_a:
                ideal = 0.5 * math.pi
            elif hi_a:
                ideal = theta - 0.5 * math.pi
            else:
                ideal = middle
            below, above = phi[first] - phi[first - 1], phi[last + 1] - phi[last]
            lo = phi[first] - (_TURN_A if lo_a else _TURN_B) * below
            hi = phi[last] + (_TURN_A if hi_a else _TURN_B) * above
            # turning away from a template-(b) quad widens its corner cells: as little
            if not hi_a:
                lo = max(lo, phi[first] - _TURN_B * above)
            if not lo_a:
                hi = min(hi, phi[last] + _TURN_B * below)
            use = (1.0 - straight) * min(max(ideal, lo), hi) + straight * middle
            if lo_a and hi_a:
                s = 2.0 / (math.sin(use) + math.sin(theta - use))
            elif lo_a:
                s = 1.0 / math.sin(use)
            elif hi_a:
                s = 1.0 / math.sin(theta - use)
            else:
                s = 1.0
            rays.append(_Ray(tuple(fan.spokes[j] for j in group), _rot(fan.e0, use), s, False,
                             tuple(use - phi[j] for j in group)))
        if out_sel and not in_sel:
            s = 1.0 / math.sin(theta) if k == 0 else 1.0
            rays.append(_Ray((fan.spokes[-1],), _unit(self.pts[fan.spokes[-1]] - pa), s, True,
                             (0.0,)))
        if in_sel and not out_sel:
            s = 1.0 / math.sin(theta) if k == 0 else 1.0
            rays.append(_Ray((fan.spokes[0],), fan.e0.copy(), s, True, (0.0,)))
        return rays

    def _room(self, a: int, rays: dict[int, list[_Ray]], active: set[int]) -> float:
        """The tallest stack that fits at ``a``: a fraction of the room along each ray, then
        for each quad around ``a`` the height at which what remains of it (after the layer
        cells, with the neighbours' stacks as tall) is still convex."""
        pa = self.pts[a]
        fan = self.fans[a]
        room = math.inf
        by_w = {w: r for r in rays[a] for w in r.ws}
        for r in rays[a]:
            for w, turn in zip(r.ws, r.turns, strict=True):
                share = 0.5 if w in active else 1.0
                length = math.hypot(*(self.pts[w] - pa)) * max(math.cos(turn), 0.3)
                room = min(room, ROOM_FRACTION * share * length / r.s)
        for j, q in enumerate(fan.quads):
            lo, hi = by_w.get(fan.spokes[j]), by_w.get(fan.spokes[j + 1])
            if lo is None and hi is None:                  # template (c)/(d) at a
                c = self.qs[q].tolist()
                opposite = self.pts[c[(c.index(a) + 2) % 4]] - pa
                half = 0.5 * fan.angles[-1]
                bis = _rot(fan.e0, half)
                room = min(room, ROOM_FRACTION * float(opposite @ bis) * math.sin(half))
                continue
            rest = self._remainders(a, q, lo, hi, rays)
            if rest is None or self._convex(rest(room)):
                continue
            lo_h, hi_h = 0.0, room
            for _ in range(14):
                mid = 0.5 * (lo_h + hi_h)
                if self._convex(rest(mid)):
                    lo_h = mid
                else:
                    hi_h = mid
            room = min(room, ROOM_FRACTION * lo_h)
        return max(room, 0.0)

    def _remainders(self, a: int, q: int, lo: _Ray | None, hi: _Ray | None,
                    rays: dict[int, list[_Ray]]) -> Callable[[float], list[np.ndarray]] | None:
        """What remains of quad ``q`` once stacks of height ``H`` are cut out at ``a`` (and at
        the other end of its layered edge), as a function of ``H``."""
        c = self.qs[q].tolist()
        j = c.index(a)
        P = [self.pts[v] for v in c]
        pa = P[j]

        def tip(v: int, toward: int) -> np.ndarray | None:
            """Where the stack of ``v`` toward ``toward`` goes, per unit height."""
            r = next((r for r in rays.get(v, ()) if toward in r.ws), None)
            return None if r is None else r.s * r.u

        if lo is not None and lo is hi:                      # merged (b): the corner moves
            step = lo.s * lo.u
            return lambda H: [[pa + H * step, P[(j + 1) % 4], P[(j + 2) % 4], P[j - 1]]]
        if lo is not None and hi is not None:                # template (b)
            vb, vd = lo.s * lo.u, hi.s * hi.u
            return lambda H: [[pa + H * vb, P[(j + 1) % 4], P[(j + 2) % 4], pa + H * (vb + vd)],
                              [pa + H * (vb + vd), P[(j + 2) % 4], P[j - 1], pa + H * vd]]
        # template (a): the layered edge is (a, next) or (previous, a)
        k = j if (c[j], c[(j + 1) % 4]) in self.sel else (j - 1) % 4
        u, w = c[k], c[(k + 1) % 4]
        tu, tw = tip(u, c[k - 1]), tip(w, c[(k + 2) % 4])
        if tu is None or tw is None:
            return None
        pu, pw = P[k], P[(k + 1) % 4]
        px, py = P[(k + 2) % 4], P[k - 1]
        return lambda H: [[pu + H * tu, pw + H * tw, px, py]]

    def _convex(self, quads: list[list[np.ndarray]]) -> bool:
        """Every corner of every quad strictly convex (scaled Jacobian above the minimum)."""
        for quad in quads:
            for k in range(4):
                e1 = quad[(k + 1) % 4] - quad[k]
                e2 = quad[k - 1] - quad[k]
                cross = e1[0] * e2[1] - e1[1] * e2[0]
                if cross <= MIN_SCALED_JACOBIAN * math.hypot(*e1) * math.hypot(*e2):
                    return False
        return True

    def _stack(self, room: float) -> tuple[np.ndarray, tuple[float, float, float] | None]:
        """Cumulative heights ``(N + 1,)`` within ``room``: nominal if it fits, else with the
        growth lowered (first height kept), else the nominal stack scaled down (growth kept).
        The second value is ``(room, first height, growth)`` when thinned."""
        nom = self.nominal
        N, T, G = self.N, self.T, self.G
        if nom[-1] <= room:
            return nom, None
        if G > 1.0 and N * T <= room:
            lo, hi = 1.0, G
            for _ in range(60):
                g = 0.5 * (lo + hi)
                if T * (g ** N - 1.0) / (g - 1.0) > room:
                    hi = g
                else:
                    lo = g
            g = lo
            h = np.concatenate([[0.0], np.cumsum(T * g ** np.arange(N))])
            return h, (room, T, g)
        h = nom * (room / nom[-1])
        return h, (room, h[1], G)

    # --- one attempt --------------------------------------------------------------------------

    def build(self, straight: dict[int, float], scale: dict[int, float]) -> _Build:
        """One attempt, with the rays of each vertex straightened by ``straight`` and its
        room scaled by ``scale``: the split mesh and the quads whose cells failed."""
        active = sorted(self.active)
        self._xy: list[tuple[float, float]] = []
        self._owner: dict[int, int] = {}
        self._boundary_new: list[int] = []
        rays = {a: self._rays(a, straight.get(a, 0.0)) for a in active}
        room = {a: self._room(a, rays, self.active) * scale.get(a, 1.0) for a in active}
        room = self._graded(room)
        self._H: dict[int, np.ndarray] = {}
        thinned = {}
        for a in active:
            self._H[a], info = self._stack(room[a])
            if info is not None:
                thinned[a] = info
        raypts: dict[tuple[int, int], list[int]] = {}
        for a in active:
            pa = self.pts[a]
            H = self._H[a]
            for r in rays[a]:
                ids = [self._add(pa + (H[i] * r.s) * r.u, owner=a) for i in range(1, self.N + 1)]
                if r.on_boundary:
                    self._boundary_new.extend(ids)
                for w in r.ws:
                    raypts[(a, w)] = ids
        cells: list[tuple[int, int, int, int]] = []
        parent: list[int] = []
        counts = {"a": 0, "b": 0, "b_merged": 0, "c": 0, "d": 0}
        splits: dict[tuple[int, int], list[int]] = {}
        self._splits = splits
        done = set()
        for a in active:
            for q in self.fans[a].quads:
                if q in done:
                    continue
                done.add(q)
                c = self.qs[q].tolist()
                sides = [raypts.get((c[j], c[(j + 1) % 4]), [])
                         + raypts.get((c[(j + 1) % 4], c[j]), [])[::-1] for j in range(4)]
                sflag = [(c[j], c[(j + 1) % 4]) in self.sel for j in range(4)]
                for j in range(4):
                    e = (c[j], c[(j + 1) % 4])
                    if sides[j] and (e[1], e[0]) not in self.dedge:
                        splits[e] = list(sides[j])
                for cell in self._split(q, c, sides, sflag, counts):
                    cells.append(cell)
                    parent.append(q)
        xy = np.array(self._xy, dtype=np.float64).reshape(-1, 2)
        points = np.concatenate([self.pts, xy])
        if self.curve is not None and self._boundary_new:
            ids = np.array(self._boundary_new)
            points[ids] = np.asarray(self.curve(points[ids].copy()), dtype=np.float64)
        new = np.array(cells, dtype=np.int64).reshape(-1, 4)
        keep = np.setdiff1d(np.arange(len(self.qs)), np.array(sorted(done), dtype=np.int64))
        quads = np.concatenate([self.qs[keep], new])
        par = np.concatenate([keep, np.array(parent, dtype=np.int64)])
        parent_arr = np.array(parent, dtype=np.int64)
        sj = _min_sj(points[new]) if len(new) else np.empty(0)
        bad = parent_arr[sj <= self.limit[parent_arr]]
        return _Build(points, quads, par, np.unique(bad), counts, splits, thinned)

    def _graded(self, room: dict[int, float]) -> dict[int, float]:
        """Room limited so neighbouring stacks along the boundary differ by at most `GRADING`."""
        nbr: dict[int, list[int]] = {}
        for a, b in self.sel:
            nbr.setdefault(a, []).append(b)
            nbr.setdefault(b, []).append(a)
        out = dict(room)
        heap = [(r, v) for v, r in out.items()]
        heapq.heapify(heap)
        while heap:
            r, v = heapq.heappop(heap)
            if r > out[v]:
                continue
            for w in nbr.get(v, ()):
                if r * GRADING < out[w]:
                    out[w] = r * GRADING
                    heapq.heappush(heap, (out[w], w))
        return out

    def _add(self, p: Iterable[float], owner: int | None = None) -> int:
        i = len(self.pts) + len(self._xy)
        x, y = p
        self._xy.append((float(x), float(y)))
        if owner is not None:
            self._owner[i] = owner
        return i

    def _pos(self, i: int) -> np.ndarray:
        n0 = len(self.pts)
        return self.pts[i] if i < n0 else np.array(self._xy[i - n0])

    # --- the templates ------------------------------------------------------------------------

    def _leading(self, v: int, side: list[int], q: int) -> list[int]:
        """The stack of ``v`` at the start of a side (nearest ``v`` first)."""
        col = side[:self.N]
        if len(col) < self.N or any(self._owner.get(i) != v for i in col):
            raise _Unsupported(q)
        return col

    def _trailing(self, v: int, side: list[int], q: int) -> list[int]:
        """The stack of ``v`` at the end of a side (nearest ``v`` first)."""
        col = side[len(side) - self.N:][::-1]
        if len(side) < self.N or any(self._owner.get(i) != v for i in col):
            raise _Unsupported(q)
        return col

    def _split(self, q: int, corners: list[int], sides: list[list[int]], sflag: list[bool],
               counts: dict[str, int]) -> list[tuple[int, int, int, int]]:
        """Split one input quad by its templates, one boundary feature at a time: a corner with
        two layered edges (c)/(d), then a layered edge (a), then a boundary vertex (b)."""
        cells, _, used = self._solve(q, (corners, sides, sflag))
        for k, v in used.items():
            counts[k] += v
        return cells

    def _solve(self, q: int, piece: tuple[list[int], list[list[int]], list[bool]]
               ) -> tuple[list[tuple[int, ...]], float, dict[str, int]]:
        """Cells, their worst scaled Jacobian and the templates used, for one piece of quad
        ``q``. Template (b) has a few ways (how far its corner vertices reach): they are tried
        in order until every cell below is valid (two boundary vertices in one quad can need
        the second one's corner pulled in)."""
        c, sd, sf = piece
        cd = [j for j in range(4) if sf[j] and sf[j - 1]]
        if len(cd) > 1:
            raise _Unsupported(q)
        used = {"a": 0, "b": 0, "b_merged": 0, "c": 0, "d": 0}
        if cd:
            cells, rest, kind = self._template_cd(q, cd[0], c, sd)
        elif any(sf):
            cells, rest = self._template_a(q, sf.index(True), c, sd, sf)
            kind = "a"
        elif any(v in self.active for v in c):
            j = next(j for j in range(4) if c[j] in self.active)
            block = self._template_b(q, j, c, sd, sf)
            if isinstance(block, list):                      # merged (b): nothing to choose
                cells, rest, kind = [], block, "b_merged"
            else:
                return self._solve_b(q, *block, used)
        else:
            if any(sd):
                raise _Unsupported(q)
            return [tuple(c)], self._quality([tuple(c)]), used
        used[kind] += 1
        out = list(cells)
        worst = self._quality(cells) if cells else math.inf
        for r in rest:
            sub, qual, sub_used = self._solve(q, r)
            out += sub
            worst = min(worst, qual)
            for k, v in sub_used.items():
                used[k] += v
        return out, worst, used

    def _solve_b(self, q: int, options: tuple[float, ...], make: Callable, used: dict[str, int]
                 ) -> tuple[list[tuple[int, ...]], float, dict[str, int]]:
        """Template (b) made the first way that leaves every cell below it valid (else the
        best way)."""
        used["b"] += 1
        tried: list[tuple[float, float]] = []
        for option in (*options, None):
            last = option is None
            if last:                                   # none valid: redo the best one
                option = max(tried)[1]
            mark = self._mark()
            cells, rest = make(option)
            out, worst = list(cells), self._quality(cells)
            sub_used = dict.fromkeys(used, 0)
            for r in rest:
                sub, qual, u = self._solve(q, r)
                out += sub
                worst = min(worst, qual)
                for key, v in u.items():
                    sub_used[key] += v
            if worst > self.limit[q] or last:
                for key, v in sub_used.items():
                    used[key] += v
                return out, worst, used
            tried.append((worst, option))
            self._restore(mark)
        raise AssertionError("unreachable")

    def _quality(self, cells: list[tuple[int, ...]]) -> float:
        """Worst corner scaled Jacobian of a few cells (plain Python: they are small)."""
        n0, base, new = len(self.pts), self._pts_list, self._xy
        worst = math.inf
        for cell in cells:
            xy = [base[i] if i < n0 else new[i - n0] for i in cell]
            for k in range(4):
                (x0, y0), (x1, y1), (x2, y2) = xy[k - 1], xy[k], xy[(k + 1) % 4]
                ax, ay, bx, by = x2 - x1, y2 - y1, x0 - x1, y0 - y1
                den = math.sqrt((ax * ax + ay * ay) * (bx * bx + by * by))
                worst = min(worst, (ax * by - ay * bx) / den if den > 0 else -1.0)
        return worst

    def _mark(self) -> int:
        return len(self._xy)

    def _restore(self, mark: int) -> None:
        """Forget the points added since ``mark`` (a rejected way of closing template (b))."""
        first = len(self.pts) + mark
        del self._xy[mark:]
        while self._owner and next(reversed(self._owner)) >= first:
            self._owner.popitem()
        while self._boundary_new and self._boundary_new[-1] >= first:
            self._boundary_new.pop()

    def _template_a(self, q: int, j: int, c: list[int], sd: list[list[int]], sf: list[bool]):
        """Template (a): the quad's edge ``u -> w`` is on the boundary; the layer lines join
        the stacks of ``u`` and ``w`` on the two side edges."""
        N = self.N
        u, w, x, y = c[j], c[(j + 1) % 4], c[(j + 2) % 4], c[j - 1]
        if sd[j]:
            raise _Unsupported(q)
        U = [u] + self._trailing(u, sd[j - 1], q)
        W = [w] + self._leading(w, sd[(j + 1) % 4], q)
        cells = [(U[i - 1], W[i - 1], W[i], U[i]) for i in range(1, N + 1)]
        rest = ([U[N], W[N], x, y],
                [[], sd[(j + 1) % 4][N:], sd[(j + 2) % 4], sd[j - 1][:len(sd[j - 1]) - N]],
                [False, False, sf[(j + 2) % 4], False])
        return cells, [rest]

    def _template_b(self, q: int, j: int, c: list[int], sd: list[list[int]], sf: list[bool]):
        """Template (b): the quad touches the boundary at ``v`` only; per layer a corner cell
        and two strips wrap around ``v``, the innermost corner vertex being a valence-3 EP, and
        the rest (a hexagon) splits into two quads by the diagonal from the outermost corner
        vertex to the opposite vertex.

        Returns the ways to try (how far the corner vertices reach along the corner's diagonal:
        the parallelogram first, shorter ones where two boundary vertices share the quad) and
        a function making the cells and remaining pieces for one way. When both sides carry
        the same stack (merged (b)), the quad is not split: its corner moves to the top, and
        only that piece is returned.
        """
        N = self.N
        v, b, cc, d = c[j], c[(j + 1) % 4], c[(j + 2) % 4], c[j - 1]
        B = self._leading(v, sd[j], q)
        D = self._trailing(v, sd[j - 1], q)
        rest_b, rest_d = sd[j][N:], sd[j - 1][:len(sd[j - 1]) - N]
        s1, s2 = sf[(j + 1) % 4], sf[(j + 2) % 4]
        if B == D:
            return [([B[-1], b, cc, d], [rest_b, sd[(j + 1) % 4], sd[(j + 2) % 4], rest_d],
                     [False, s1, s2, False])]

        def make(reach: float) -> tuple[list[tuple[int, ...]], list[tuple]]:
            pv = self._pos(v)
            V = [self._add(pv + reach * (self._pos(B[i]) + self._pos(D[i]) - 2.0 * pv))
                 for i in range(N)]
            cells = [(v, B[0], V[0], D[0])]
            for i in range(N - 1):
                cells.append((B[i], B[i + 1], V[i + 1], V[i]))
                cells.append((V[i], V[i + 1], D[i + 1], D[i]))
            diag: list[int] = []
            if cc in self.active:
                # the layers of the opposite vertex cross the new diagonal as well
                pc = self._pos(cc)
                vec = self._pos(V[-1]) - pc
                H = self._H[cc]
                ln = math.hypot(*vec)
                k = min(1.0, 0.45 * ln / max(H[-1], 1e-300))
                diag = [self._add(pc + (H[i] * k / ln) * vec, owner=cc) for i in range(1, N + 1)]
            rest = [([B[-1], b, cc, V[-1]], [rest_b, sd[(j + 1) % 4], diag, []],
                     [False, s1, False, False]),
                    ([V[-1], cc, d, D[-1]], [diag[::-1], sd[(j + 2) % 4], rest_d, []],
                     [False, s2, False, False])]
            return cells, rest

        return _B_REACH, make

    def _template_cd(self, q: int, j: int, c: list[int], sd: list[list[int]]):
        """Templates (c) and (d) at corner ``a``, both of whose edges are on the boundary.

        (c) runs the layer lines' corners up the bisector (one valence-3 EP). (d) inserts
        ``N`` boundary vertices on each edge, joined by spokes to the layer corners, so every
        new vertex is regular. (d) is taken unless it is invalid or clearly worse.
        """
        N = self.N
        a, n, x, p = c[j], c[(j + 1) % 4], c[(j + 2) % 4], c[j - 1]
        if sd[j] or sd[j - 1]:
            raise _Unsupported(q)
        Pc = [p] + self._trailing(p, sd[(j + 2) % 4], q)
        Nc = [n] + self._leading(n, sd[(j + 1) % 4], q)
        H = self._H[a]
        pa = self._pos(a)
        un, up = _unit(self._pos(n) - pa), _unit(self._pos(p) - pa)
        alpha = _angle(un, up) % (2.0 * math.pi)
        half = 0.5 * alpha
        bis = _rot(un, half)
        geo: dict[Any, np.ndarray] = {("m", i): pa + (H[i] / math.sin(half)) * bis
                                      for i in range(1, N + 1)}

        def M(i: int) -> Any:
            return a if i == 0 else ("m", i)

        def where(k: Any) -> np.ndarray:
            return self._pos(k) if isinstance(k, int) else geo[k]

        def quality(cells: list[tuple]) -> float:
            return float(_min_sj(np.array([[where(k) for k in cl] for cl in cells])).min())

        c_cells = []
        for i in range(1, N + 1):
            c_cells.append((Pc[i - 1], M(i - 1), M(i), Pc[i]))
            c_cells.append((M(i - 1), Nc[i - 1], Nc[i], M(i)))
        remainder = (Pc[N], M(N), Nc[N], x)
        q_c = quality(c_cells + [remainder])

        # the spokes' feet: orthogonal to the edges first, then nearer or farther, within the
        # edges (their far ends carry the neighbours' stacks)
        best = None
        foot = H[N] / math.tan(half)
        span = 0.45 * min(math.hypot(*(self._pos(n) - pa)), math.hypot(*(self._pos(p) - pa)))
        for f in (1.0, 0.8, 1.25, 0.6, 1.6, 0.4, 2.2, 0.25):
            spread = min(foot * f, span) / H[N]
            d_geo, d_cells = self._d_layout(Pc, Nc, H, pa, un, up, spread, M, where)
            geo.update(d_geo)
            qd = quality(d_cells + [remainder])
            if best is None or qd > best[0]:
                best = (qd, d_geo, d_cells)
        q_d, d_geo, d_cells = best
        lim = self.limit[q]
        use_d = q_d > lim and q_d >= D_OVER_C * q_c or q_c <= lim
        geo.update(d_geo)
        cells = d_cells if use_d else c_cells
        ids: dict[Any, int] = {}

        def real(k: Any) -> int:
            if isinstance(k, int):
                return k
            if k not in ids:
                ids[k] = self._add(geo[k])
                if k[0] in ("s", "r") and len(k) == 2:
                    self._boundary_new.append(ids[k])
            return ids[k]

        out = [tuple(real(k) for k in cl) for cl in cells]
        if use_d:
            self._splits[(p, a)] = [real(("s", i)) for i in range(N, 0, -1)]
            self._splits[(a, n)] = [real(("r", i)) for i in range(1, N + 1)]
        rest = ([real(k) for k in remainder],
                [[], [], sd[(j + 1) % 4][N:], sd[(j + 2) % 4][:len(sd[(j + 2) % 4]) - N]],
                [False, False, False, False])
        return out, [rest], "d" if use_d else "c"

    def _d_layout(self, Pc: list[int], Nc: list[int], H: np.ndarray, pa: np.ndarray,
                  un: np.ndarray, up: np.ndarray, spread: float, M: Callable[[int], Any],
                  where: Callable[[Any], np.ndarray]) -> tuple[dict, list[tuple]]:
        """Template (d) for ``N`` layers. Spoke ``j`` runs from the new boundary vertex at
        ``spread * H_j`` from ``a`` (one on each edge) to the corner ``m_j`` of layer line
        ``j``, crossing the lower layer lines at their heights; band ``i`` (between layer lines
        ``i - 1`` and ``i``) is crossed by the spokes ``j > i``, and its corner cell joins
        ``m_{i-1}`` to ``m_i``. Every new vertex has valence 4."""
        N = self.N
        geo: dict[Any, np.ndarray] = {}
        for jj in range(1, N + 1):
            top = where(M(jj))
            for key, u in (("s", up), ("r", un)):
                base = pa + (spread * H[jj]) * u
                geo[(key, jj)] = base
                for i in range(1, jj):
                    geo[(key.upper(), jj, i)] = base + (H[i] / H[jj]) * (top - base)

        def spoke(key: str, jj: int) -> Callable[[int], Any]:
            return lambda i: M(jj) if i == jj else ((key, jj) if i == 0 else
                                                    (key.upper(), jj, i))

        def column(col: list[int]) -> Callable[[int], Any]:
            return lambda i: col[i]

        cells: list[tuple] = []
        for i in range(1, N + 1):
            left = [column(Pc)] + [spoke("s", jj) for jj in range(N, i, -1)]
            right = [spoke("r", jj) for jj in range(i + 1, N + 1)] + [column(Nc)]
            s_i, r_i = spoke("s", i), spoke("r", i)
            for A, B in itertools.pairwise(left):
                cells.append((A(i - 1), B(i - 1), B(i), A(i)))
            L = left[-1]
            cells.append((L(i - 1), s_i(i - 1), M(i), L(i)))
            cells.append((s_i(i - 1), M(i - 1), r_i(i - 1), M(i)))
            F = right[0]
            cells.append((r_i(i - 1), F(i - 1), F(i), M(i)))
            for A, B in itertools.pairwise(right):
                cells.append((A(i - 1), B(i - 1), B(i), A(i)))
        return geo, cells


# ---------------------------------------------------------------------------------------------
# making room: a band of one row along a loop whose first row is too thin for the stack
# ---------------------------------------------------------------------------------------------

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
    advance: Callable[..., Any],
) -> RoomResult:
    """Leave room for a layer stack of height ``stack`` along the closed loops of
    ``boundary_edges`` whose first row of quads is too thin for it.

    Around such a loop, the quads near it are removed and replaced by a band of one quad per
    boundary edge, ``BAND_MARGIN * stack / ROOM_FRACTION`` thick, and ``advance(xy, loops)``
    meshes what lies between the band and the rest of the mesh (``xy`` ``(k, 2)``, ``loops``
    the outer CCW and the band's CW loop as ids into ``xy``; it returns the new points and the
    quads on ids into ``xy`` followed by them). The
    boundary itself is untouched (same vertices, same edges), so its seeds keep their
    curvature. A loop where that fails (the band would reach another boundary, cross itself,
    or the re-meshing fails or is not valid) keeps its quads; ``notes`` says where.
    """
    pts = np.asarray(points, dtype=np.float64)
    qs = np.asarray(quads, dtype=np.int64)
    reg = np.asarray(region)
    notes: list[str] = []
    if stack <= 0 or len(qs) == 0:
        return RoomResult(pts, qs, reg, 0, notes)
    need = stack / ROOM_FRACTION
    directed = {(int(a), int(b)) for q in qs.tolist() for a, b in zip(q, q[1:] + q[:1])}
    nxt: dict[int, int] = {}
    for a, b in np.asarray(boundary_edges, dtype=np.int64).reshape(-1, 2).tolist():
        if (a, b) not in directed:
            a, b = b, a
        if (a, b) in directed and (b, a) not in directed:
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
    short = _shortest_interior_edge(pts, qs)
    banded = 0
    for loop in loops:
        if short[loop].min() * BAND_MARGIN >= need:
            continue
        out = None
        for clearance in _BAND_CLEARANCE:
            try:
                out = _band(pts, qs, reg, loop, BAND_MARGIN * need, clearance, advance)
                break
            except _NoBand as err:
                why = err
                if err.final:
                    break
        if out is None:
            notes.append(f"no room made for the layers along the loop through "
                         f"{_xy(pts[loop[0]])}: {why}")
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


class _NoBand(Exception):
    """Why a loop cannot get a band; ``final`` when a wider re-meshed area cannot help."""

    def __init__(self, why: str, final: bool = False) -> None:
        super().__init__(why)
        self.final = final


def _shortest_interior_edge(pts: np.ndarray, qs: np.ndarray) -> np.ndarray:
    """Per vertex, the shortest mesh edge at it that is not on the boundary (inf if none)."""
    n = len(pts)
    a = qs.ravel()
    b = np.roll(qs, -1, axis=1).ravel()
    key, cnt = np.unique(np.minimum(a, b) * n + np.maximum(a, b), return_counts=True)
    u, w = key // n, key % n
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
          clearance: float, advance: Callable[..., Any]
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    if _min_sj(allp[band]).min() < _BAND_MIN_SJ:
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
        new_xy, fill_local = advance(allp[loc], [lp_outer, lp_band])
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
    from .improve.smoothing import smooth
    from .improve.optimize import optimize_worst

    fixed = np.ones(len(out_pts), dtype=bool)
    fixed[n0 + m:] = False
    out_pts = smooth(out_pts, out_q, fixed)
    out_pts, _ = optimize_worst(out_pts, out_q, fixed)   # the worst re-meshed quads, max-min
    new = np.vstack([band, fill])
    worst = float(_min_sj(out_pts[new]).min())
    if worst < min(_BAND_QUALITY, float(_min_sj(pts[qs[removed]]).min())):
        raise _NoBand(f"the quads re-meshed around the band would be poor (worst scaled "
                      f"Jacobian {worst:.2g})")
    area_old = _area(pts[qs[removed]]).sum()
    area_new = _area(out_pts[new]).sum()
    if not abs(area_new - area_old) <= 1e-9 * max(abs(area_old), 1e-300) + 1e-12:
        raise _NoBand("the quads around the band would not cover the removed ones exactly")
    return out_pts, out_q, out_r


def _area(xy: np.ndarray) -> np.ndarray:
    x, y = xy[..., 0], xy[..., 1]
    return 0.5 * (x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y).sum(axis=-1)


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
        areas = [abs(_area(pts[np.array(lp)])) for lp in loops]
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
