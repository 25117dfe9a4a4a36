"""The closures of a large mesh's leftover loops, each on a window of the mesh around it.

``closure.close_remaining`` closes loop after loop on the whole mesh: each closure copies the
quad array, scans it for the quads around the loop and stacks its own at the end, so a mesh
of n quads with O(n) leftover loops costs O(n^2) (18 of the 41 CPU seconds of a 900k-quad
plate). ``close_all`` keeps the mesh in growable buffers instead (``Buffers``: a removed quad is
only marked dead, new quads and points go at the end, a vertex -> quads index finds the
quads around a loop) and runs ``closure.close_one`` on a *window*: the quads within
``RINGS`` vertex rings of the loop, their vertices renumbered in the same order. The result
is spliced back: quads the closure kept stay where they were (``closure._stack`` tells which
they are), its new ones go at the end, its new points after the others; so the mesh is the
one ``close_remaining`` makes, quad for quad and bit for bit.

That holds while the closure works well inside its window. Every vertex it changed (moved,
or on a quad it removed or added) must lie more than ``MARGIN`` rings inside the window's
edge (vertices with quads outside it); otherwise the window is grown to ``WIDE_RINGS``
rings and, failing that too, the loop is closed on the whole mesh as
``close_remaining`` does. So is a loop the window cannot close (a local split, which may
take in other open loops, runs only on the whole mesh).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import MeshingError
from . import closure
from .closure import close_one, close_remaining

__all__ = ["Buffers", "LOCAL_MIN_QUADS", "close_all"]

LOCAL_MIN_QUADS = 20_000
"""Meshes with fewer quads close their loops on the whole mesh (``close_remaining``)."""
RINGS = 12
"""Vertex rings of quads around a loop in its first window (an own-quad closure looks
at most 11 rings out: ``closure.untangle_close`` drops at most 8 doublets)."""
WIDE_RINGS = 24
"""...and in its second."""
MARGIN = 2
"""Rings between the window's edge and anything a closure may change."""


def close_all(points, quads, remaining, boundary, max_size, counts, *, policy):
    """``close_remaining(points, quads, remaining, boundary, max_size, counts,
    policy=policy)``, the same mesh; on windows (module docstring) for a large mesh."""
    if len(quads) < LOCAL_MIN_QUADS or len(remaining) < 2:
        return close_remaining(points, quads, remaining, boundary, max_size, counts,
                               policy=policy)
    buf = Buffers(points, quads, boundary)
    consumed: set[int] = set()
    for li, loop in enumerate(remaining):
        if li in consumed:
            continue
        if not any(buf.close_on_window(loop, rings, max_size, counts, policy)
                   for rings in (RINGS, WIDE_RINGS)):
            p, q, b = buf.arrays()
            buf = Buffers(*close_one(p, q, b, loop, li, remaining, consumed, max_size,
                                     counts, policy=policy))
    return buf.arrays()


class Buffers:
    """A mesh being closed: points, quads and boundary flags in growable arrays, quads marked
    dead when removed, and a vertex -> quads index (CSR for the first quads, a scan of the
    appended ones)."""

    def __init__(self, points: np.ndarray, quads: np.ndarray, boundary: np.ndarray):
        n, m = len(points), len(quads)
        self.P = np.array(points, np.float64)
        self.B = np.array(boundary)
        self.Q = np.array(quads, np.int64).reshape(-1, 4)
        self.n_p, self.n_q, self.n0 = n, m, m
        self.alive = np.ones(m, np.bool_)
        self.deg = np.bincount(self.Q.ravel(), minlength=n).astype(np.int64)
        order = np.argsort(self.Q.ravel(), kind="stable")
        self.inc = (order // 4).astype(np.int64)
        self.ptr = np.zeros(n + 1, np.int64)
        np.cumsum(self.deg, out=self.ptr[1:])
        self.vmark = np.zeros(n, np.int64)
        self.rmark = np.zeros(m, np.int64)
        self.stamp = 0

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(points, quads, boundary): the live quads in order."""
        n = self.n_p
        return self.P[:n].copy(), self.Q[:self.n_q][self.alive[:self.n_q]], self.B[:n].copy()

    def _grow_points(self, k: int) -> None:
        need = self.n_p + k
        if need > len(self.P):
            cap = max(need, len(self.P) + len(self.P) // 2)
            self.P = _grown(self.P, cap)
            self.B = _grown(self.B, cap)
            self.deg = _grown(self.deg, cap)
            self.vmark = _grown(self.vmark, cap)

    def _grow_quads(self, k: int) -> None:
        need = self.n_q + k
        if need > len(self.Q):
            cap = max(need, len(self.Q) + len(self.Q) // 2)
            self.Q = _grown(self.Q, cap)
            self.alive = _grown(self.alive, cap)
            self.rmark = _grown(self.rmark, cap)

    def window(self, verts: np.ndarray, rings: int) -> np.ndarray:
        """Rows of the live quads within ``rings`` vertex rings of ``verts``, ascending
        (``topology.quads_within`` on the live quads)."""
        if self.n_q - self.n0 > max(10_000, self.n0 // 8):
            self._reindex()
        self.stamp += 1
        return _window(self.ptr, self.inc, self.Q, self.alive, self.n0, self.n_q, self.vmark,
                       self.rmark, self.stamp, np.asarray(verts, np.int64), rings)

    def _reindex(self) -> None:
        """Index every quad row (the appended ones too) in the CSR part."""
        m = self.n_q
        q = self.Q[:m].ravel()
        live = np.repeat(self.alive[:m], 4)
        order = np.argsort(q, kind="stable")
        order = order[live[order]]
        self.inc = (order // 4).astype(np.int64)
        self.ptr = np.zeros(self.n_p + 1, np.int64)
        np.cumsum(np.bincount(q[live], minlength=self.n_p), out=self.ptr[1:])
        self.n0 = m

    def close_on_window(self, loop, rings: int, max_size, counts, policy) -> bool:
        """Close ``loop`` by ``close_one`` on the window of ``rings`` rings around it and
        splice the result in; False (nothing changed) when the window is not enough."""
        loop = np.asarray(loop, np.int64)
        rows = self.window(loop, rings)
        sub = self.Q[rows]
        ids = np.unique(np.concatenate([sub.ravel(), loop]))
        lq = np.searchsorted(ids, sub)
        n_old = len(ids)
        lp = self.P[ids]
        mine = dict(counts)
        closure._TAGS = {id(lq): (lq, np.arange(len(lq)))}
        try:
            p2, q2, _b2 = close_one(lp.copy(), lq, self.B[ids], np.searchsorted(ids, loop), 0,
                                    [], set(), max_size, mine, policy=policy,
                                    last_resort=False)
            tags = closure._TAGS.get(id(q2), (None, None))[1]
        except MeshingError:
            return False
        finally:
            closure._TAGS = None
        if tags is None:
            return False
        k = int((tags >= 0).sum())
        if (tags[:k] < 0).any():  # not the kept rows first: cannot happen (``_stack``)
            return False
        kept = np.zeros(len(lq), bool)
        kept[tags[:k]] = True
        # the window's edge: vertices with quads outside it, and MARGIN rings inside them
        local_deg = np.bincount(lq.ravel(), minlength=n_old)
        unsafe = local_deg < self.deg[ids]
        for _ in range(MARGIN):
            unsafe = unsafe | np.bincount(lq[unsafe[lq].any(axis=1)].ravel(),
                                          minlength=n_old).astype(bool)
        moved = (p2[:n_old] != lp).any(axis=1)
        touched = moved.copy()
        touched[lq[~kept].ravel()] = True
        new = q2[k:]
        touched[new[new < n_old]] = True
        if (touched & unsafe).any():
            return False
        # splice: moved points, new points, dead quads, new quads
        self.P[ids[moved]] = p2[:n_old][moved]
        n_new = len(p2) - n_old
        self._grow_points(n_new)
        self.P[self.n_p:self.n_p + n_new] = p2[n_old:]
        self.B[self.n_p:self.n_p + n_new] = 0
        gmap = np.concatenate([ids, self.n_p + np.arange(n_new)])
        self.n_p += n_new
        dead = rows[~kept]
        self.alive[dead] = False
        np.subtract.at(self.deg, self.Q[dead].ravel(), 1)
        self._grow_quads(len(new))
        g = gmap[new]
        self.Q[self.n_q:self.n_q + len(g)] = g
        self.alive[self.n_q:self.n_q + len(g)] = True
        self.n_q += len(g)
        np.add.at(self.deg, g.ravel(), 1)
        counts.clear()
        counts.update(mine)
        return True


def _grown(a: np.ndarray, cap: int) -> np.ndarray:
    out = np.zeros((cap,) + a.shape[1:], a.dtype)
    out[:len(a)] = a
    return out


@njit(cache=True)
def _window(ptr, inc, Q, alive, n0, n_q, vmark, rmark, stamp, verts, rings):
    frontier = np.empty(max(16, 8 * len(verts)), np.int64)
    nf = 0
    for v in verts:
        if vmark[v] != stamp:
            vmark[v] = stamp
            if nf == len(frontier):
                frontier = np.concatenate((frontier, np.empty(len(frontier), np.int64)))
            frontier[nf] = v
            nf += 1
    out = np.empty(64, np.int64)
    n_out = 0
    for r in range(rings):
        start = n_out
        for t in range(nf):  # the live quads at the newly marked vertices
            v = frontier[t]
            if v + 1 < len(ptr):
                for j in range(ptr[v], ptr[v + 1]):
                    row = inc[j]
                    if alive[row] and rmark[row] != stamp:
                        rmark[row] = stamp
                        if n_out == len(out):
                            out = np.concatenate((out, np.empty(len(out), np.int64)))
                        out[n_out] = row
                        n_out += 1
        for row in range(n0, n_q):  # and the quads appended since the index was built
            if alive[row] and rmark[row] != stamp:
                for k in range(4):
                    if vmark[Q[row, k]] == stamp:
                        rmark[row] = stamp
                        if n_out == len(out):
                            out = np.concatenate((out, np.empty(len(out), np.int64)))
                        out[n_out] = row
                        n_out += 1
                        break
        if r + 1 < rings:
            nf = 0
            for t in range(start, n_out):
                row = out[t]
                for k in range(4):
                    u = Q[row, k]
                    if vmark[u] != stamp:
                        vmark[u] = stamp
                        if nf == len(frontier):
                            frontier = np.concatenate((frontier, np.empty(len(frontier),
                                                                          np.int64)))
                        frontier[nf] = u
                        nf += 1
    return np.sort(out[:n_out])
