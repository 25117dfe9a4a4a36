"""The editable quad mesh of the topological clean-up: local edits, their energy, their check.

This is the clean-up's environment, shared by the greedy pass (``cleanup.reduce_eps``) and the
learned one (``learned_cleanup``). ``EditMesh`` holds the quads as a list (None once removed)
with a vertex -> quad ids map; ``Editor`` enumerates the edits around a vertex and applies
them, either topologically only (``apply`` / ``undo``: exact energy change, no geometry) or
for real (``commit``: the patch smoothed and checked, undone when it is not good enough).

Edits (each a tuple ``(gain, removed quad ids, added quads, merge, kind, split)``, ``gain``
the change of the energy's EP part from the valences alone):

* **diagonal collapse** (``ep_collapse``) of a quad (a, b, c, d): a and c become one vertex;
* **edge flip** (``ep_flip``): the edge shared by two quads turned to another diagonal of
  their hexagon;
* **vertex split** (``ep_split``, the inverse of a collapse): interior vertex v of d quads is
  cut along two of its edges v-u_i, v-u_j into v and a new vertex w holding the quads
  between them, with the new quad (v, u_i, w, u_j); u_i and u_j gain an edge each.

The energy of a set of vertices is ``w_ep N_ep + N_cep + w_boundary N_birr`` (with the sum
of squared valence deviations as tie-break): interior EPs, edges joining two of them, and
mesh boundary vertices whose number of quads differs from the ideal of their angle
(``quality.boundary_ideal``), so an edit cannot just push EPs onto the boundary. Without
``ideal`` (the greedy pass) boundary vertices do not count.

``commit`` smooths the vertices the edit touched and their neighbours (``smoothing.smooth``
on the patch) and keeps the edit only if every quad of the patch is strictly convex with a
scaled Jacobian of at least ``min(floor, the patch's worst before)``, the patch's mean
scaled Jacobian drops by at most ``mean_drop`` and every moved vertex is surrounded once. All
tests are on dimensionless quantities, so scale and offset do not matter.
"""

from __future__ import annotations

from collections import defaultdict, deque
from collections.abc import Callable, Iterable

import numpy as np

from ._candidates import extended_candidates, plain_candidates
from ._energy import OUT_OF_REACH, EnergyMixin
from ._patch import _quality_kernel, _relax_patch, _wrap_all

__all__ = ["EditMesh", "Editor", "patch_quality", "visit_eps"]

class EditMesh(EnergyMixin):
    """Quads as a list (None once removed) with a vertex -> quad ids map, edited in place.

    ``frozen``: boundary, shared or fixed vertices (never merged, moved or split); ``outer``:
    the cut around the edited part, whose valences must not change. ``ideal`` (optional, per
    vertex): the ideal number of quads of each frozen vertex; with it the energy counts the
    boundary (``boundary`` marks the mesh boundary vertices) and frozen interior vertices.
    ``spare`` extra rows in ``p`` take the vertices that splits create.
    """

    def __init__(self, points: np.ndarray, quads: np.ndarray, region: np.ndarray,
                 frozen: np.ndarray, outer: np.ndarray, *, ideal: np.ndarray | None = None,
                 boundary: np.ndarray | None = None, w_ep: float = 1.0,
                 w_boundary: float = 1.0, spare: int = 0):
        self.n_used = len(points)
        if spare:
            points = np.vstack([points, np.zeros((spare, 2))])
            frozen = np.concatenate([frozen, np.zeros(spare, bool)])
            outer = np.concatenate([outer, np.zeros(spare, bool)])
        self.p = points
        self.q: list[list[int] | None] = quads.tolist()
        self.r: list[int] = region.tolist()
        self.vq: defaultdict[int, set[int]] = defaultdict(set)
        for i, t in enumerate(self.q):
            for v in t:
                self.vq[v].add(i)
        self.frozen: list[bool] = np.asarray(frozen, bool).tolist()
        self.outer: list[bool] = np.asarray(outer, bool).tolist()
        self.extended = ideal is not None
        if self.extended:
            pad = len(self.p) - len(ideal)
            self.ideal = np.concatenate([ideal, np.full(pad, 4)]).astype(np.int64).tolist()
            self.bnd = np.concatenate([boundary, np.zeros(pad, bool)]).tolist()
            self.w_ep = w_ep
            self.w_b = w_boundary

    def new_vertex(self) -> int:
        """A fresh vertex id (the arrays grow when the spare rows run out)."""
        if self.n_used >= len(self.p):
            grow = max(16, len(self.p) // 4)
            self.p = np.vstack([self.p, np.zeros((grow, 2))])
            self.frozen += [False] * grow
            self.outer += [False] * grow
            if self.extended:
                self.ideal += [4] * grow
                self.bnd += [False] * grow
        self.n_used += 1
        return self.n_used - 1

    # ------------------------------------------------------------------ topology
    def deg(self, v: int) -> int:
        return len(self.vq[v])

    def is_ep(self, v: int) -> bool:
        return (not self.frozen[v]) and len(self.vq[v]) not in (0, 4)

    def irregular(self, v: int) -> bool:
        """v's number of quads is not its ideal (extended energy only)."""
        k = len(self.vq[v])
        return k != 0 and k != self.ideal[v]

    def nbrs(self, v: int) -> set[int]:
        out: set[int] = set()
        for i in self.vq[v]:
            t = self.q[i]
            k = t.index(v)
            out.add(t[(k + 1) % 4])
            out.add(t[(k + 3) % 4])
        return out

    def adjacent(self, a: int, b: int) -> bool:
        """a-b is an edge of some quad."""
        for i in self.vq[a] & self.vq[b]:
            t = self.q[i]
            k = t.index(a)
            if t[(k + 1) % 4] == b or t[(k + 3) % 4] == b:
                return True
        return False

    def edge_quads(self, a: int, b: int) -> list[int]:
        out = []
        for i in self.vq[a] & self.vq[b]:
            t = self.q[i]
            k = t.index(a)
            if t[(k + 1) % 4] == b or t[(k + 3) % 4] == b:
                out.append(i)
        return out

    def fan(self, v: int) -> tuple[list[int], list[int]] | None:
        """v's neighbours u_0..u_{d-1} counter-clockwise and the quads Q_i between u_i and
        u_{i+1}; None unless v's quads close a fan around it."""
        nxt = {}
        for i in self.vq[v]:
            t = self.q[i]
            k = t.index(v)
            nxt[t[(k + 1) % 4]] = (t[(k + 3) % 4], i)
        if not nxt:
            return None
        u0 = min(nxt)
        us, qs, u = [u0], [], u0
        for _ in range(len(nxt)):
            if u not in nxt:
                return None
            w, i = nxt[u]
            qs.append(i)
            if w == u0:
                break
            us.append(w)
            u = w
        if len(us) != len(nxt) or len(qs) != len(nxt):
            return None
        return us, qs

    def remove(self, i: int) -> tuple[list[int], int]:
        t = self.q[i]
        vq = self.vq
        for v in t:
            vq[v].discard(i)
        self.q[i] = None
        return t, self.r[i]

    def add(self, t: list[int], reg: int) -> int:
        q = self.q
        i = len(q)
        q.append(list(t))
        self.r.append(reg)
        vq = self.vq
        for v in t:
            vq[v].add(i)
        return i


def patch_quality(p: np.ndarray, quads: list[list[int]]) -> tuple[float, float]:
    """(worst, mean) scaled Jacobian of the quads (a non-convex corner counts as <= 0)."""
    if not quads:
        return 1.0, 1.0
    return _quality_kernel(p, np.asarray(quads, np.int64))


class Editor:
    """The edits of an ``EditMesh``: enumeration, topological apply / undo, checked commit."""

    def __init__(self, m: EditMesh, floor: float, mean_drop: float, smooth_iters: int,
                 splits: bool = False, relax_rings: int = 1):
        self.m = m
        self.relax_rings = relax_rings
        self.floor = floor
        self.mean_drop = mean_drop
        self.smooth_iters = smooth_iters
        self.use_splits = splits
        self.counts = {"ep_collapse": 0, "ep_flip": 0}
        if splits:
            self.counts["ep_split"] = 0
        # edits refused for their geometry, by (removed quad ids, added quads): quad ids are
        # never reused, so the same edit is not tried again while its quads are unchanged
        self.refused: set = set()

    # --------------------------------------------------------------- the edits
    def collapse(self, i: int, k: int) -> tuple | None:
        """Merging corner k + 2 of quad i into corner k, if that is topologically allowed."""
        m = self.m
        t = m.q[i]
        a, b, c, d = t[k], t[(k + 1) % 4], t[(k + 2) % 4], t[(k + 3) % 4]
        if m.frozen[a] or m.frozen[c]:
            return None
        if m.deg(b) <= 2 or m.deg(d) <= 2:
            return None
        gain = m.n_ep_after({a: m.deg(a) + m.deg(c) - 2, c: 0, b: m.deg(b) - 1,
                             d: m.deg(d) - 1})
        if gain > 0:
            return None
        if (m.nbrs(a) & m.nbrs(c)) - {b, d}:
            return None
        removed = [i]
        added = []
        for j in m.vq[c]:
            if j == i:
                continue
            tj = m.q[j]
            if a in tj or m.r[j] != m.r[i]:
                return None
            removed.append(j)
            added.append([a if v == c else v for v in tj])
        return gain, removed, added, (a, c), "ep_collapse", None

    def flips(self, a: int, b: int) -> list[tuple]:
        """Turning edge a-b (shared by two quads of one region) to either other diagonal of
        their hexagon, where topologically allowed."""
        m = self.m
        if m.frozen[a] and m.frozen[b]:
            return []
        eq = m.edge_quads(a, b)
        if len(eq) != 2 or m.r[eq[0]] != m.r[eq[1]]:
            return []
        i1, i2 = eq
        t1 = m.q[i1]
        k = t1.index(a)
        if t1[(k + 1) % 4] != b:
            i1, i2 = i2, i1
            t1 = m.q[i1]
            k = t1.index(a)
        t2 = m.q[i2]
        # t1 = (a, b, c, d) ccw, t2 = (b, a, e, f) ccw
        c, d = t1[(k + 2) % 4], t1[(k + 3) % 4]
        k2 = t2.index(b)
        if t2[(k2 + 1) % 4] != a:
            return []
        e, f = t2[(k2 + 2) % 4], t2[(k2 + 3) % 4]
        vq = m.vq
        da, db = len(vq[a]), len(vq[b])
        if len({a, b, c, d, e, f}) != 6 or da <= 2 or db <= 2:
            return []
        base = {a: da - 1, b: db - 1}
        out = []
        for (x, y, qa, qb) in ((c, e, [c, d, a, e], [e, f, b, c]),
                               (d, f, [d, a, e, f], [f, b, c, d])):
            gain = m.n_ep_after({**base, x: len(vq[x]) + 1, y: len(vq[y]) + 1})
            if gain <= 0 and not m.adjacent(x, y):
                out.append((gain, [i1, i2], [qa, qb], None, "ep_flip", None))
        return out

    def splits(self, v: int) -> list[tuple]:
        """Cutting interior vertex v along two of its edges v-u_i, v-u_j (at least two quads
        on each side): v keeps one side, a new vertex w the other, with the new quad
        (v, u_i, w, u_j)."""
        m = self.m
        if m.frozen[v]:
            return []
        f = m.fan(v)
        if f is None:
            return []
        us, qs = f
        d = len(us)
        out = []
        for i in range(d):
            for s in range(2, d - 1):
                if s > d - s or (2 * s == d and i >= d // 2):
                    continue  # each cut once: the side of w is the smaller one
                j = (i + s) % d
                ui, uj = us[i], us[j]
                if m.vq[ui] & m.vq[uj]:
                    continue
                gain = m.n_ep_after({v: d - s + 1, ui: m.deg(ui) + 1, uj: m.deg(uj) + 1})
                if gain >= OUT_OF_REACH:
                    continue
                gain += (m.w_ep if m.extended else 1) * (s + 1 != 4)
                if gain > 0:
                    continue
                side = [qs[(i + k) % d] for k in range(s)]
                fan_side = tuple(us[(i + k) % d] for k in range(s + 1))
                out.append((gain, side, None, None, "ep_split", (v, ui, uj, fan_side)))
        return out

    def candidates(self, v: int, limit: float, memo: dict | None = None) -> list[tuple]:
        """The edits around v that leave at most ``limit`` more EPs (by valence), best first
        (``memo``: see ``_candidates.extended_candidates``)."""
        m = self.m
        if not m.extended and not self.use_splits:
            return plain_candidates(self, v, limit)
        if m.extended and self.use_splits:
            return extended_candidates(self, v, limit, memo)
        return self.candidates_by_edit(v, limit)

    def candidates_by_edit(self, v: int, limit: float) -> list[tuple]:
        """``candidates`` from ``collapse``, ``flips`` and ``splits`` (the reference of the
        inlined ``_candidates``)."""
        m = self.m
        cands = []
        edges = set()
        for i in sorted(m.vq[v]):
            t = m.q[i]
            kv = t.index(v)
            for k in (kv, (kv + 1) % 4):  # both diagonals of each quad of v
                e = self.collapse(i, k)
                if e is not None and e[0] <= limit:
                    cands.append(e)
            for k in range(4):  # every edge of each quad of v
                a, b = t[k], t[(k + 1) % 4]
                edges.add((min(a, b), max(a, b)))
        for a, b in sorted(edges):
            cands.extend(e for e in self.flips(a, b) if e[0] <= limit)
        if self.use_splits:
            cands.extend(e for e in self.splits(v) if e[0] <= limit)
        cands.sort(key=lambda e: e[0])  # stable: collapses before flips on ties
        return cands

    # --------------------------------------------------------------- applying
    def _added(self, edit: tuple) -> tuple[list[list[int]], int | None]:
        """The quads an edit adds (a split's new vertex numbered now) and that vertex."""
        _g, removed, added, _merge, kind, split = edit
        if split is None:
            return added, None
        v, ui, uj, fan_side = split
        w = self.m.new_vertex()
        p = self.m.p
        p[w] = p[v] + 0.35 * (p[list(fan_side)].mean(axis=0) - p[v])
        out = [[w if x == v else x for x in self.m.q[i]] for i in removed]
        out.append([v, ui, w, uj])
        return out, w

    def apply(self, edit: tuple, parts: dict | None = None, energy: bool = True
              ) -> tuple[tuple, float, list[list[int]]]:
        """Apply ``edit`` topologically (no geometry): (undo token, change of the energy,
        the quads added). ``parts``: ``EditMesh.energy_of``'s cache for the mesh as it is
        now; ``energy`` False: the change is not computed (0.0)."""
        m = self.m
        removed, merge = edit[1], edit[3]
        added, w = self._added(edit)
        if not energy:
            old = [m.remove(i) for i in removed]
            reg = old[0][1]
            return (([m.add(t, reg) for t in added], removed, old, w), 0.0, added)
        q, vq = m.q, m.vq
        verts = set()
        for i in removed:
            verts.update(q[i])
        for t in added:
            verts.update(t)
        before = m.energy(verts)[0] if parts is None else m.energy_of(verts, parts)
        old = []  # EditMesh.remove and add inlined
        r = m.r
        for i in removed:
            t = q[i]
            for v in t:
                vq[v].discard(i)
            q[i] = None
            old.append((t, r[i]))
        reg = old[0][1]
        new_ids = []
        for t in added:
            i = len(q)
            q.append(list(t))
            r.append(reg)
            for v in t:
                vq[v].add(i)
            new_ids.append(i)
        if merge:
            verts.discard(merge[1])
        after = m.energy(verts)[0]
        return (new_ids, removed, old, w), after - before, added

    def undo(self, token: tuple) -> None:
        """Undo the last ``apply`` (edits are undone last first)."""
        new_ids, removed, old, w = token
        self._undo(new_ids, removed, old)
        if w is not None:
            self.m.n_used -= 1

    def commit(self, edit: tuple, neutral: bool = False):
        """Apply ``edit`` and keep it if the energy drops (``neutral``: does not grow) and the
        smoothed patch is good, else undo it. Returns False, or the token ``take_back``
        needs to undo it."""
        m = self.m
        _g, removed, added, merge, kind, split = edit
        key = self.key(edit)
        if key in self.refused:
            return False
        added, w = self._added(edit)
        p = m.p
        verts = set()
        for i in removed:
            verts.update(m.q[i])
        for t in added:
            verts.update(t)
        before_e = m.energy(verts)
        old_quads = [m.q[i] for i in removed]
        # the patch whose quality is judged: removed quads plus quads around movable vertices
        old = [m.remove(i) for i in removed]
        reg = old[0][1]
        new_ids = [m.add(t, reg) for t in added]
        after_e = m.energy(verts - ({merge[1]} if merge else set()))
        if (after_e[0] > before_e[0]) if neutral else (after_e >= before_e):
            self.undo((new_ids, removed, old, w))
            return False
        # movable vertices: those of the new quads and their neighbours (``relax_rings``
        # rings of them), not frozen
        core = set()
        for t in added:
            core.update(t)
        movable = set()
        for v in core:
            if not m.frozen[v] and m.vq[v]:
                movable.add(v)
                for u in m.nbrs(v):
                    if not m.frozen[u]:
                        movable.add(u)
        for _ in range(self.relax_rings - 1):
            for v in list(movable):
                for u in m.nbrs(v):
                    if not m.frozen[u]:
                        movable.add(u)
        patch_ids = set(new_ids)
        for v in movable:
            patch_ids.update(m.vq[v])
        patch_ids = sorted(patch_ids)
        # quality before: the old quads plus the untouched patch quads at their old positions
        keep_old = [m.q[i] for i in patch_ids if i not in new_ids]
        w0, mu0 = patch_quality(p, old_quads + keep_old)
        saved = {v: p[v].copy() for v in movable}
        if merge is not None:
            a, c = merge
            p[a] = 0.5 * (p[a] + p[c])
            if patch_quality(p, [m.q[i] for i in m.vq[a]])[0] <= 0.0:
                nb = list(m.nbrs(a))
                p[a] = p[nb].mean(axis=0)  # the midpoint folds a quad: try the neighbours' mean
        if split is not None:
            v, _ui, _uj, fan_side = split
            pv = p[v].copy()
            p[w] = pv + 0.35 * (p[list(fan_side)].mean(axis=0) - pv)
            p[v] = pv + 0.35 * (p[list(m.nbrs(v))].mean(axis=0) - pv)
        qarr = np.array([m.q[i] for i in patch_ids], np.int64)
        mov = np.array(sorted(movable), np.int64)
        if len(mov):
            _relax_patch(p, qarr, mov, self.smooth_iters)
        w1, mu1 = _quality_kernel(p, qarr)
        # every movable vertex has quads (it is on an added quad or a neighbour of one), all
        # of them in the patch
        ok = (w1 >= min(self.floor, w0) and w1 > 0.0
              and mu1 >= mu0 - self.mean_drop
              and _wrap_all(p, qarr, mov))
        if not ok:
            for v, xy in saved.items():
                p[v] = xy
            self.undo((new_ids, removed, old, w))
            self.refused.add(key)
            return False
        self.counts[kind] += 1
        return new_ids, removed, old, saved, kind, w, added

    @staticmethod
    def key(edit: tuple) -> tuple:
        """What ``refused`` knows an edit by."""
        _g, removed, added, _merge, _kind, split = edit
        return tuple(sorted(removed)), tuple(map(tuple, added)) if added is not None else split

    def take_back(self, token) -> None:
        """Undo an edit that ``commit`` kept (it must be the last one)."""
        new_ids, removed, old, saved, kind, w, _added = token
        for v, xy in saved.items():
            self.m.p[v] = xy
        self.undo((new_ids, removed, old, w))
        self.counts[kind] -= 1

    def _undo(self, new_ids, removed, old):
        m = self.m
        q, r, vq = m.q, m.r, m.vq
        for i in new_ids:
            for v in q[i]:
                vq[v].discard(i)
        for i, (t, reg) in zip(removed, old):
            q[i] = t
            r[i] = reg
            for v in t:
                vq[v].add(i)
        # drop the slots the edit appended (they are the last ones)
        if new_ids:
            del m.q[min(new_ids):]
            del m.r[min(new_ids):]

    def _relax(self, quads: list[list[int]], movable: set[int]) -> None:
        """Smooth the movable vertices of the patch in place (local copy, local ids)."""
        if movable:
            _relax_patch(self.m.p, np.array(quads, np.int64), np.array(sorted(movable), np.int64),
                         self.smooth_iters)

    def ring(self, v: int) -> set[int]:
        """v, its neighbours and theirs."""
        out = {v} | self.m.nbrs(v)
        for u in list(out):
            out |= self.m.nbrs(u)
        return out

    def revisit(self, added: list[list[int]]) -> set[int]:
        """The vertices within two rings of the quads ``added``."""
        out = set()
        for u in {u for t in added for u in t}:
            if self.m.vq[u]:
                out |= self.ring(u)
        return out


def visit_eps(m: EditMesh, eps: np.ndarray, visit: Callable[[int], Iterable[int]],
              limit: int) -> None:
    """Visit every EP of the mask ``eps`` in turn, at most ``limit`` edits in all:
    ``visit(v)`` edits around v and returns the vertices it changed (empty: no edit); the EPs
    among those are queued again."""
    first = np.flatnonzero(eps)  # the mask may be shorter than m.p (room for split vertices)
    queue = deque(int(v) for v in first)
    queued = np.zeros(len(m.p), bool)
    queued[first] = True
    edits = 0
    while queue and edits < limit:
        v = queue.popleft()
        queued[v] = False
        again = visit(v)
        if again:
            edits += 1
            for u in again:
                if m.is_ep(u) and not queued[u]:
                    queued[u] = True
                    queue.append(u)
