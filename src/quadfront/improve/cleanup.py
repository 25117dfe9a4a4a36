"""Topological clean-up: fewer extraordinary points (EPs) and close EP pairs (cEPs).

An advancing front leaves its EPs where fronts meet and loops close, often side by side
(a valence-3 vertex next to a valence-5 one, two 3s on one quad). The paper's score
``R^ep = (1 - N_ep / N) (1 - N_cep / N)`` (eq. 12) punishes both. This pass edits the
connectivity locally, the way classical quad clean-up does (Canann et al. 1998; Verma and
Tautges 2016), and keeps an edit only when it lowers ``N_ep + N_cep`` over the vertices it
touches (or keeps it and lowers the sum of (valence - 4)^2) *and* the quads it makes are
good. Around each EP, the candidate edits are tried in order of the EPs they leave (counted
from the valences alone), so a collapse that removes four EPs goes before one that moves
them; when none helps, an edit that keeps the EP count (moving an EP, say) is tried with
each edit around the vertices it changed that then lowers the count, and both are kept only
together (two-step moves bring EPs two edges apart together):

* **diagonal collapse** of a quad (a, b, c, d): a and c become one vertex; b and d lose an
  edge each. It removes a 3-3 pair on a diagonal, and a 3-x-3-y quad of two 5s entirely;
* **edge flip**: the edge shared by two quads is turned to one of the two other diagonals of
  their hexagon; its ends lose an edge each and the new diagonal's ends gain one.

(A doublet, an interior vertex of two quads, cannot occur: one of its two angles is at least
180 degrees, and every quad here is strictly convex.) Only the quads within a few vertex
rings of an EP are edited; the vertices on the cut around them keep their valence.

Only interior vertices that are not ``fixed`` are merged or moved; edges between two
regions or two fixed vertices are never flipped, so the boundary and shared curves keep
their seeds exactly. After each edit the vertices it touched and their neighbours are
smoothed locally (``smoothing.smooth`` on the patch), and the edit is undone unless every
quad of the patch is strictly convex with a scaled Jacobian of at least
``min(floor, the patch's worst before)``, the patch's mean scaled Jacobian drops by at most
``mean_drop``, and every moved vertex is surrounded once (its corner angles sum to 2 pi).
So validity is kept: each edit replaces a disc of convex quads by a disc of convex quads
with the same outline. All tests are on dimensionless quantities (scaled Jacobians, angles),
so scale and offset do not matter.
"""

from __future__ import annotations

from collections import defaultdict, deque

import numpy as np
from numba import njit

from ..geometry import quad_min_sj, wraps_once
from ..topology import boundary_vertex_mask
from ..smoothing import smooth

__all__ = ["reduce_eps"]

_RINGS = 5  # vertex rings around the EPs that the pass may edit


class _Mesh:
    """Quads as a list (None once removed) with a vertex -> quad ids map, edited in place."""

    def __init__(self, points: np.ndarray, quads: np.ndarray, region: np.ndarray,
                 frozen: np.ndarray, outer: np.ndarray):
        self.p = points
        self.q: list[list[int] | None] = quads.tolist()
        self.r: list[int] = region.tolist()
        self.vq: defaultdict[int, set[int]] = defaultdict(set)
        for i, t in enumerate(self.q):
            for v in t:
                self.vq[v].add(i)
        self.frozen = frozen  # boundary, shared or fixed: never merged, moved or made an EP test
        self.outer = outer    # on the cut around the edited part: its degree must not change

    # ------------------------------------------------------------------ topology
    def deg(self, v: int) -> int:
        return len(self.vq[v])

    def is_ep(self, v: int) -> bool:
        return (not self.frozen[v]) and len(self.vq[v]) not in (0, 4)

    def n_ep_after(self, deg: dict[int, int]) -> int:
        """Change of N_ep if the degrees became ``deg`` (vertex -> new degree, 0: removed)."""
        d = 0
        for v, k in deg.items():
            if self.outer[v]:
                return 1 << 20
            if self.frozen[v]:
                continue
            d += (k not in (0, 4)) - (len(self.vq[v]) != 4)
        return d

    def nbrs(self, v: int) -> set[int]:
        out: set[int] = set()
        for i in self.vq[v]:
            t = self.q[i]
            k = t.index(v)
            out.add(t[(k + 1) % 4])
            out.add(t[(k + 3) % 4])
        return out

    def edge_quads(self, a: int, b: int) -> list[int]:
        out = []
        for i in self.vq[a] & self.vq[b]:
            t = self.q[i]
            k = t.index(a)
            if t[(k + 1) % 4] == b or t[(k + 3) % 4] == b:
                out.append(i)
        return out

    def energy(self, verts) -> tuple[int, int]:
        """(N_ep + N_cep, sum of (deg - 4)^2) over ``verts`` and the edges that touch them."""
        ep = 0
        dev = 0
        edges = set()
        for v in verts:
            if not self.vq[v]:
                continue
            if self.is_ep(v):
                ep += 1
                d = len(self.vq[v]) - 4
                dev += d * d
                for u in self.nbrs(v):
                    if self.is_ep(u):
                        edges.add((min(u, v), max(u, v)))
        return ep + len(edges), dev

    def remove(self, i: int) -> tuple[list[int], int]:
        t = self.q[i]
        for v in t:
            self.vq[v].discard(i)
        self.q[i] = None
        return t, self.r[i]

    def add(self, t: list[int], reg: int) -> int:
        i = len(self.q)
        self.q.append(list(t))
        self.r.append(reg)
        for v in t:
            self.vq[v].add(i)
        return i


def _patch_quality(p: np.ndarray, quads: list[list[int]]) -> tuple[float, float]:
    """(worst, mean) scaled Jacobian of the quads (a non-convex corner counts as <= 0)."""
    if not quads:
        return 1.0, 1.0
    return _quality_kernel(p, np.asarray(quads, np.int64))


@njit(cache=True)
def _quality_kernel(p: np.ndarray, qs: np.ndarray) -> tuple[float, float]:
    worst = 1.0
    tot = 0.0
    for i in range(qs.shape[0]):
        w = quad_min_sj(p[qs[i]])
        tot += w
        worst = min(worst, w)
    return worst, tot / qs.shape[0]


class _Cleaner:
    def __init__(self, m: _Mesh, floor: float, mean_drop: float, smooth_iters: int,
                 two_step: bool = True):
        self.m = m
        self.two_step = two_step
        self.floor = floor
        self.mean_drop = mean_drop
        self.smooth_iters = smooth_iters
        self.counts = {"ep_collapse": 0, "ep_flip": 0}
        # edits refused for their geometry, by (removed quad ids, added quads): quad ids are
        # never reused, so the same edit is not tried again while its quads are unchanged
        self.refused: set = set()

    # --------------------------------------------------------------- one edit
    def _try(self, removed: list[int], added: list[list[int]], merge: tuple[int, int] | None,
             kind: str, neutral: bool = False):
        """Replace quads ``removed`` by ``added`` (merging vertex merge[1] into merge[0]);
        keep the edit if the EP energy drops (``neutral``: does not grow) and the patch is
        good, else undo it. Returns False, or what ``_take_back`` needs to undo the edit."""
        m = self.m
        p = m.p
        key = (tuple(sorted(removed)), tuple(map(tuple, added)))
        if key in self.refused:
            return False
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
            self._undo(new_ids, removed, old)
            return False
        # movable vertices: those of the new quads and their neighbours, not frozen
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
        patch_ids = set(new_ids)
        for v in movable:
            patch_ids.update(m.vq[v])
        patch_ids = sorted(patch_ids)
        # quality before: the old quads plus the untouched patch quads at their old positions
        keep_old = [m.q[i] for i in patch_ids if i not in new_ids]
        w0, mu0 = _patch_quality(p, old_quads + keep_old)
        saved = {v: p[v].copy() for v in movable}
        if merge is not None:
            a, c = merge
            p[a] = 0.5 * (p[a] + p[c])
            if _patch_quality(p, [m.q[i] for i in m.vq[a]])[0] <= 0.0:
                nb = list(m.nbrs(a))
                p[a] = p[nb].mean(axis=0)  # the midpoint folds a quad: try the neighbours' mean
        quads = [m.q[i] for i in patch_ids]
        self._relax(quads, movable)
        w1, mu1 = _patch_quality(p, quads)
        ok = (w1 >= min(self.floor, w0) and w1 > 0.0
              and mu1 >= mu0 - self.mean_drop
              and all(wraps_once(p, [m.q[i] for i in m.vq[v]], v) for v in movable if m.vq[v]))
        if not ok:
            for v, xy in saved.items():
                p[v] = xy
            self._undo(new_ids, removed, old)
            self.refused.add(key)
            return False
        self.counts[kind] += 1
        return new_ids, removed, old, saved, kind

    def _take_back(self, token) -> None:
        """Undo an edit that ``_try`` kept (it must be the last one)."""
        new_ids, removed, old, saved, kind = token
        for v, xy in saved.items():
            self.m.p[v] = xy
        self._undo(new_ids, removed, old)
        self.counts[kind] -= 1

    def _undo(self, new_ids, removed, old):
        m = self.m
        for i in new_ids:
            m.remove(i)
        for i, (t, reg) in zip(removed, old):
            m.q[i] = t
            m.r[i] = reg
            for v in t:
                m.vq[v].add(i)
        # drop the slots the edit appended (they are the last ones)
        if new_ids:
            del m.q[min(new_ids):]
            del m.r[min(new_ids):]

    def _relax(self, quads: list[list[int]], movable: set[int]) -> None:
        """Smooth the movable vertices of the patch in place (local copy, local ids)."""
        m = self.m
        if not movable:
            return
        ids = sorted({v for t in quads for v in t})
        loc = {v: k for k, v in enumerate(ids)}
        lq = np.array([[loc[v] for v in t] for t in quads], np.int64)
        lp = m.p[ids]
        fixed = np.array([v not in movable for v in ids])
        # free vertices have closed fans in the patch: all their quads are in it
        m.p[ids] = smooth(lp, lq, fixed, iterations=self.smooth_iters)

    # --------------------------------------------------------------- the edits
    # An edit is (change of N_ep from the valences alone, removed quad ids, added quads,
    # merge or None, kind); ``visit`` tries them best first.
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
        return gain, removed, added, (a, c), "ep_collapse"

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
        if len({a, b, c, d, e, f}) != 6 or m.deg(a) <= 2 or m.deg(b) <= 2:
            return []
        base = {a: m.deg(a) - 1, b: m.deg(b) - 1}
        out = []
        for (x, y, qa, qb) in ((c, e, [c, d, a, e], [e, f, b, c]),
                               (d, f, [d, a, e, f], [f, b, c, d])):
            gain = m.n_ep_after({**base, x: m.deg(x) + 1, y: m.deg(y) + 1})
            if gain <= 0 and y not in m.nbrs(x):
                out.append((gain, [i1, i2], [qa, qb], None, "ep_flip"))
        return out

    def _candidates(self, v: int, limit: int) -> list[tuple]:
        """The edits around v that leave at most ``limit`` more EPs (by valence), best first."""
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
        cands.sort(key=lambda e: e[0])  # stable: collapses before flips on ties
        return cands

    def _revisit(self, added: list[list[int]]) -> set[int]:
        out = set()
        for u in {u for t in added for u in t}:
            if self.m.vq[u]:
                out |= self._ring(u)
        return out

    def visit(self, v: int) -> set[int]:
        """Try the edits around EP v, fewest EPs left first; failing those, an edit that keeps
        the EP count followed by one, around the vertices it changed, that lowers it. Returns
        the vertices to revisit (empty: nothing done)."""
        m = self.m
        if not m.is_ep(v):
            return set()
        cands = self._candidates(v, 0)
        for _gain, removed, added, merge, kind in cands:
            if self._try(removed, added, merge, kind):
                return self._revisit(added)
        if not self.two_step:
            return set()
        for gain, removed, added, merge, kind in cands:
            if gain != 0:
                continue
            token = self._try(removed, added, merge, kind, neutral=True)
            if not token:
                continue
            changed = {u for t in added for u in t if m.vq[u] and m.is_ep(u)}
            for u in sorted(changed):
                for _g2, r2, a2, m2, k2 in self._candidates(u, -1):
                    if self._try(r2, a2, m2, k2):
                        return self._revisit(added) | self._revisit(a2)
            self._take_back(token)
        return set()

    def _ring(self, v: int) -> set[int]:
        out = {v} | self.m.nbrs(v)
        for u in list(out):
            out |= self.m.nbrs(u)
        return out


def reduce_eps(points: np.ndarray, quads: np.ndarray, region: np.ndarray | None = None,
               fixed: np.ndarray | None = None, *, floor: float = 0.5, mean_drop: float = 0.02,
               max_edits: int | None = None, smooth_iters: int = 6, two_step: bool = True
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, int]]:
    """Lower ``N_ep + N_cep`` by diagonal collapses and edge flips (module docstring).

    ``points`` (n, 2), ``quads`` (m, 4) counter-clockwise, ``region`` (m,) region ids,
    ``fixed`` (n,) vertices that must not move. Returns (points, quads, region, counts);
    merged vertices are left unused in ``points`` (the caller compacts).
    """
    pts = np.array(points, dtype=np.float64, copy=True)
    qs = np.asarray(quads, dtype=np.int64).reshape(-1, 4)
    n = len(pts)
    reg = np.zeros(len(qs), np.int64) if region is None else np.asarray(region)
    counts = {"ep_collapse": 0, "ep_flip": 0}
    if len(qs) == 0:
        return pts, qs, reg, counts
    on_boundary = boundary_vertex_mask(qs, n)
    frozen = on_boundary.copy()
    if fixed is not None:
        frozen |= np.asarray(fixed, bool)
    deg = np.bincount(qs.ravel(), minlength=n)
    eps = ~frozen & (deg != 4) & (deg > 0)
    if not eps.any():
        return pts, qs, reg, counts
    # edit only the quads within _RINGS vertex rings of an EP; the cut around them stays put
    sel = eps.copy()
    for _ in range(_RINGS):
        sel[qs[sel[qs].any(axis=1)].ravel()] = True
    inside = sel[qs].any(axis=1)
    outer = boundary_vertex_mask(qs[inside], n) & ~on_boundary
    m = _Mesh(pts, qs[inside], reg[inside], frozen | outer, outer)
    cl = _Cleaner(m, floor, mean_drop, smooth_iters, two_step)
    queue = deque(int(v) for v in np.flatnonzero(eps))
    queued = np.zeros(n, bool)
    queued[eps] = True
    budget = max_edits if max_edits is not None else 4 * int(eps.sum())
    edits = 0
    while queue and edits < budget:
        v = queue.popleft()
        queued[v] = False
        again = cl.visit(v)
        if again:
            edits += 1
            for u in again:
                if m.is_ep(u) and not queued[u]:
                    queued[u] = True
                    queue.append(u)
    keep = [t for t in m.q if t is not None]
    keep_r = [r for t, r in zip(m.q, m.r) if t is not None]
    out_q = np.vstack([qs[~inside], np.array(keep, np.int64).reshape(-1, 4)])
    out_r = np.concatenate([reg[~inside], np.array(keep_r, dtype=reg.dtype)])
    return m.p, out_q, out_r, cl.counts
