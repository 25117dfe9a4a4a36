"""The paper's split templates (§3.1, Fig. 7), for a whole stack of ``N`` layers at once.

- **(a)** a quad with one edge on the boundary splits into layer cells stacked on that edge
  (two quads for one layer);
- **(b)** a quad touching the boundary at one vertex only splits into a corner cell and two
  strips per layer, and two quads for the rest (three quads for one layer); its innermost
  corner vertex is a valence-3 EP (and the diagonal raises the opposite vertex's valence);
- **(c)** a quad with two adjacent edges on the boundary splits along its corner diagonal
  (three quads for one layer), adding one valence-3 EP;
- **(d)** the same quad with new vertices inserted on both boundary edges (four quads for one
  layer), adding no EP; it is preferred to (c) wherever it keeps quality.

A quad's sides arrive carrying the layer vertices of the rays on them; `Splitter.split` applies
its templates one boundary feature at a time and records the new points it makes.
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from .common import angle, min_sj, rot, unit
from .selection import Selection

#: Template (d) is used instead of (c) unless its worst scaled Jacobian is below this fraction
#: of (c)'s: (d) adds no EP, (c) adds one.
D_OVER_C = 0.75

# template (b): how far its corner vertices reach, as a fraction of the parallelogram's diagonal
_B_REACH = (1.0, 0.8, 0.65)


class Unsupported(Exception):
    """A quad whose boundary pattern no template covers (the layers give way there)."""

    def __init__(self, quad: int) -> None:
        super().__init__(quad)
        self.quad = quad


class Splitter:
    """The new points of one attempt and the templates that split the quads with them.

    A point gets an id after the input's ``len(pts)`` points; ``owner`` maps a layer vertex to
    the boundary vertex whose stack it belongs to, ``boundary_new`` lists the new vertices on
    the boundary, ``splits`` the new vertices on each split input boundary edge. ``H`` holds
    each layered vertex's cumulative stack heights.
    """

    def __init__(self, sel: Selection, n_layers: int, H: dict[int, np.ndarray]) -> None:
        self.pts, self.pts_list, self.N, self.H = sel.pts, sel.pts_list, n_layers, H
        self.active, self.limit = sel.active, sel.limit
        self.xy: list[tuple[float, float]] = []
        self.owner: dict[int, int] = {}
        self.boundary_new: list[int] = []
        self.splits: dict[tuple[int, int], list[int]] = {}

    def add(self, p: Iterable[float], owner: int | None = None) -> int:
        """A new point at ``p`` (in ``owner``'s stack, if given); its id."""
        i = len(self.pts) + len(self.xy)
        x, y = p
        self.xy.append((float(x), float(y)))
        if owner is not None:
            self.owner[i] = owner
        return i

    def pos(self, i: int) -> np.ndarray:
        n0 = len(self.pts)
        return self.pts[i] if i < n0 else np.array(self.xy[i - n0])

    def _leading(self, v: int, side: list[int], q: int) -> list[int]:
        """The stack of ``v`` at the start of a side (nearest ``v`` first)."""
        col = side[:self.N]
        if len(col) < self.N or any(self.owner.get(i) != v for i in col):
            raise Unsupported(q)
        return col

    def _trailing(self, v: int, side: list[int], q: int) -> list[int]:
        """The stack of ``v`` at the end of a side (nearest ``v`` first)."""
        col = side[len(side) - self.N:][::-1]
        if len(side) < self.N or any(self.owner.get(i) != v for i in col):
            raise Unsupported(q)
        return col

    def split(self, q: int, corners: list[int], sides: list[list[int]], sflag: list[bool],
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
            raise Unsupported(q)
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
                raise Unsupported(q)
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
        """Worst corner scaled Jacobian of a few cells (plain Python: they are small).

        Its own arithmetic (one square root of the product of squared lengths, not
        `common.min_sj`'s two hypots) decides which way template (b) is made: kept as it is so
        that the meshes stay the same.
        """
        n0, base, new = len(self.pts), self.pts_list, self.xy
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
        return len(self.xy)

    def _restore(self, mark: int) -> None:
        """Forget the points added since ``mark`` (a rejected way of closing template (b))."""
        first = len(self.pts) + mark
        del self.xy[mark:]
        while self.owner and next(reversed(self.owner)) >= first:
            self.owner.popitem()
        while self.boundary_new and self.boundary_new[-1] >= first:
            self.boundary_new.pop()

    def _template_a(self, q: int, j: int, c: list[int], sd: list[list[int]], sf: list[bool]):
        """Template (a): the quad's edge ``u -> w`` is on the boundary; the layer lines join
        the stacks of ``u`` and ``w`` on the two side edges."""
        N = self.N
        u, w, x, y = c[j], c[(j + 1) % 4], c[(j + 2) % 4], c[j - 1]
        if sd[j]:
            raise Unsupported(q)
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
            pv = self.pos(v)
            V = [self.add(pv + reach * (self.pos(B[i]) + self.pos(D[i]) - 2.0 * pv))
                 for i in range(N)]
            cells = [(v, B[0], V[0], D[0])]
            for i in range(N - 1):
                cells.append((B[i], B[i + 1], V[i + 1], V[i]))
                cells.append((V[i], V[i + 1], D[i + 1], D[i]))
            diag: list[int] = []
            if cc in self.active:
                # the layers of the opposite vertex cross the new diagonal as well
                pc = self.pos(cc)
                vec = self.pos(V[-1]) - pc
                H = self.H[cc]
                ln = math.hypot(*vec)
                k = min(1.0, 0.45 * ln / max(H[-1], 1e-300))
                diag = [self.add(pc + (H[i] * k / ln) * vec, owner=cc) for i in range(1, N + 1)]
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
            raise Unsupported(q)
        Pc = [p] + self._trailing(p, sd[(j + 2) % 4], q)
        Nc = [n] + self._leading(n, sd[(j + 1) % 4], q)
        H = self.H[a]
        pa = self.pos(a)
        un, up = unit(self.pos(n) - pa), unit(self.pos(p) - pa)
        alpha = angle(un, up) % (2.0 * math.pi)
        half = 0.5 * alpha
        bis = rot(un, half)
        geo: dict[Any, np.ndarray] = {("m", i): pa + (H[i] / math.sin(half)) * bis
                                      for i in range(1, N + 1)}

        def M(i: int) -> Any:
            return a if i == 0 else ("m", i)

        def where(k: Any) -> np.ndarray:
            return self.pos(k) if isinstance(k, int) else geo[k]

        def quality(cells: list[tuple]) -> float:
            return float(min_sj(np.array([[where(k) for k in cl] for cl in cells])).min())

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
        span = 0.45 * min(math.hypot(*(self.pos(n) - pa)), math.hypot(*(self.pos(p) - pa)))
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
                ids[k] = self.add(geo[k])
                if k[0] in ("s", "r") and len(k) == 2:
                    self.boundary_new.append(ids[k])
            return ids[k]

        out = [tuple(real(k) for k in cl) for cl in cells]
        if use_d:
            self.splits[(p, a)] = [real(("s", i)) for i in range(N, 0, -1)]
            self.splits[(a, n)] = [real(("r", i)) for i in range(1, N + 1)]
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
