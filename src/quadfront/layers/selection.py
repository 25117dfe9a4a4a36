"""The layered boundary: which boundary edges carry layers, the fan of quads around each of
their vertices, and giving up on edges (with a warning saying where and why)."""
from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..errors import MeshingError
from .common import MIN_SCALED_JACOBIAN, angle, fmt_xy, min_sj, unit

# a chain end whose single quad opens wider than this cannot end the layers (degenerate cell)
_MAX_END_ANGLE = math.radians(150.0)


@dataclass
class Fan:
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


class Selection:
    """The selected boundary edges ``edges`` (oriented with the domain on their left), the
    quads ``touched`` by their vertices with their directed edges ``dedge`` (``(u, w) ->
    (quad, side)``), the `Fan` of each layered vertex, and per quad the ``limit`` its split
    cells' scaled Jacobian must exceed. ``warnings`` says which edges were given up and why.

    Raises `MeshingError` for edges that are not boundary edges of the mesh and for inverted
    or degenerate quads near them.
    """

    def __init__(self, pts: np.ndarray, qs: np.ndarray, edges: np.ndarray) -> None:
        self.pts, self.qs = pts, qs
        self.pts_list = pts.tolist()
        self.warnings: list[str] = []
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

        chosen: set[tuple[int, int]] = set()
        for a, b in edges.tolist():
            if a == b:
                raise MeshingError(f"boundary edge ({a}, {b}) joins a vertex to itself")
            fwd, back = (a, b) in self.dedge, (b, a) in self.dedge
            if fwd and back:
                raise MeshingError(
                    f"edge ({a}, {b}) from {fmt_xy(pts[a])} to {fmt_xy(pts[b])} is shared by "
                    "two quads (a curve between regions?): layers go on outer or hole "
                    "boundaries only")
            if not (fwd or back):
                raise MeshingError(f"({a}, {b}) from {fmt_xy(pts[a])} to {fmt_xy(pts[b])} is "
                                   "not an edge of the mesh")
            chosen.add((a, b) if fwd else (b, a))
        self.edges = chosen
        self._active: set[int] | None = None
        self.fans: dict[int, Fan] = {v: self._fan(v) for v in np.unique(
            np.array(sorted(chosen))).tolist()}
        self._drop_unsupported_patterns()

    # --- the mesh around the selection ----------------------------------------------------------

    def _check_input_quads(self, touched: np.ndarray) -> None:
        """Refuse inverted or degenerate quads near the boundary; note how good each is (a
        split cell must reach `MIN_SCALED_JACOBIAN`, or half its quad's own if that is less)."""
        sj = min_sj(self.pts[self.qs[touched]])
        self.limit = np.full(len(self.qs), MIN_SCALED_JACOBIAN)
        self.limit[touched] = np.minimum(MIN_SCALED_JACOBIAN, 0.5 * sj)
        bad = np.flatnonzero(sj <= 1e-12)
        if bad.size:
            q = int(touched[bad[0]])
            raise MeshingError(
                f"input quad {q} near {fmt_xy(self.pts[self.qs[q]].mean(axis=0))} is not "
                f"strictly convex and counter-clockwise (scaled Jacobian {sj[bad[0]]:.3g}); "
                "layers need a valid mesh")

    def _fan(self, a: int) -> Fan:
        """The fan of quads around boundary vertex ``a`` (a walk across its interior edges)."""
        n = self._outgoing.get(a)
        if n is None:
            raise MeshingError(f"boundary vertex {a} at {fmt_xy(self.pts[a])} has more than one "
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
            angles.append(angles[-1] + angle(self.pts[nb] - pa, self.pts[pv] - pa))
            if (a, int(pv)) not in self.dedge:
                break
            q, j = self.dedge[(a, int(pv))]
        return Fan(quads, spokes, np.array(angles), unit(self.pts[n] - pa))

    def _outgoing_boundary_edges(self) -> dict[int, int]:
        """``a -> n`` for every boundary edge ``(a, n)`` near the selection (a vertex with two
        outgoing boundary edges, a pinch, is left out)."""
        out: dict[int, int] = {}
        for (u, w) in self.dedge:
            if (w, u) not in self.dedge:
                out[u] = -1 if u in out else w
        return {u: w for u, w in out.items() if w >= 0}

    # --- the selected edges ---------------------------------------------------------------------

    @property
    def active(self) -> set[int]:
        """The layered boundary vertices: endpoints of the selected edges."""
        if self._active is None:
            self._active = {v for e in self.edges for v in e}
        return self._active

    def out_sel(self, a: int) -> bool:
        """The boundary edge leaving ``a`` is layered."""
        return (a, self.fans[a].spokes[0]) in self.edges

    def in_sel(self, a: int) -> bool:
        """The boundary edge arriving at ``a`` is layered."""
        return (self.fans[a].spokes[-1], a) in self.edges

    def _deselect(self, edge: tuple[int, int], why: str) -> None:
        self.edges.discard(edge)
        self._active = None
        a, b = edge
        self.warnings.append(
            f"no layers on the boundary edge from {fmt_xy(self.pts[a])} to "
            f"{fmt_xy(self.pts[b])}: " + why)

    def _drop_unsupported_patterns(self) -> None:
        """Leave out edges no template can layer: quads with three or four selected edges, and
        layer ends in a single quad that opens almost flat (its end cell would degenerate)."""
        changed = True
        while changed:
            changed = False
            for q in self.touched.tolist():
                c = self.qs[q].tolist()
                s = [(c[j], c[(j + 1) % 4]) in self.edges for j in range(4)]
                if sum(s) >= 3:
                    j = next(j for j in range(4) if s[j] and s[j - 1] and s[(j + 1) % 4])
                    self._deselect((c[j], c[(j + 1) % 4]),
                                   "its quad has three or more edges on the layered boundary")
                    changed = True
            for a in sorted(self.active):
                fan = self.fans[a]
                o, i = self.out_sel(a), self.in_sel(a)
                if len(fan.quads) == 1 and o != i and fan.angles[-1] > _MAX_END_ANGLE:
                    edge = (a, fan.spokes[0]) if o else (fan.spokes[-1], a)
                    self._deselect(edge, "the layers cannot end there (the boundary is almost "
                                   "straight and one quad holds the corner)")
                    changed = True

    # --- giving up ------------------------------------------------------------------------------

    def give_up(self, where: set[int], why: str) -> None:
        """Stop the layers one edge earlier at the chain ends among ``where``; leave the loops
        through the other vertices unlayered."""
        ends = {v for v in where if self.out_sel(v) != self.in_sel(v)}
        for v in sorted(ends):
            fan = self.fans[v]
            edge = (v, fan.spokes[0]) if self.out_sel(v) else (fan.spokes[-1], v)
            if edge in self.edges:
                self._deselect(edge, why)
        if where - ends:
            self._drop_loops(where - ends, why)
        self._drop_unsupported_patterns()

    def _drop_loops(self, seeds: set[int], why: str) -> None:
        """Leave the whole layered loops (or chains) through ``seeds`` unlayered."""
        chain = self._chains(seeds)
        edges = [e for e in self.edges if e[0] in chain]
        for e in edges:
            self.edges.discard(e)
        self._active = None
        if edges:
            where = min(seeds)
            self.warnings.append(
                f"no layers on the {len(edges)} boundary edges of the loop through "
                f"{fmt_xy(self.pts[where])}: {why}")

    def _chains(self, seeds: Iterable[int]) -> set[int]:
        """All layered vertices connected to ``seeds`` along selected edges."""
        nbr: dict[int, list[int]] = {}
        for a, b in self.edges:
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
