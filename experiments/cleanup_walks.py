"""Controls for the learned clean-up's EP target: long directed walks and wider relaxation.

    python experiments/cleanup_walks.py              # the 37 held-out domains' front meshes

On the front meshes ``mesh()`` hands to its clean-up (``learn.cleanup_data.capture``), after
the learned pass as ``mesh()`` runs it:

- ``relax 2``: the learned pass whose commits smooth two rings of free vertices around an
  edit's new quads (10 sweeps) before judging its patch, instead of one ring (6 sweeps);
- ``walks``: then, around every EP left, a second search for *long* chains: EP-neutral edits
  that move the EPs of the chain strictly closer (in the plane) to a target irregular vertex
  3 to ``--rings`` rings away (the ``--targets`` nearest in rings), up to ``--depth`` edits,
  beam 3, 2, then 1, 300 candidates per search, ended by an edit that lowers the energy;
  each chain committed edit by edit with the same geometry check; then the learned pass
  again around what moved.

Prints, per variant, the means of EP, close pairs, boundary irregularity and worst / mean
scaled Jacobian right after the clean-up, its time, and for the walks how many searches found
a chain and how many chains passed the geometry check.
"""
from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from quadfront.improve import learned_cleanup as lc
from quadfront.improve.edits import visit_eps
from quadfront.learn.cleanup_data import capture
from quadfront.quality import per_quad_scaled_jacobian, report


class Walk(lc.Search):
    """Chains that walk the EPs they move towards ``target``, strictly closer at every edit."""

    target = -1
    rings = 8
    n_targets = 3

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.stats = Counter()
        self.lengths = Counter()

    def _metric(self, us) -> float:
        pt = self.m.p[self.target]
        return min((float(np.hypot(*(self.m.p[u] - pt))) for u in us), default=np.inf)

    def _dfs(self, front, level, acc, path, found):
        m = self.m
        vq, frozen = m.vq, m.frozen
        deeper = level + 1 < self.depth
        parts: dict = {}
        here = self._metric(front)
        kids = []
        for e in self._children(front):
            if self._nodes >= self.budget:
                break
            self._nodes += 1
            token, d, added = self.apply(e, parts)
            a = acc + d
            nxt = key = None
            if 0 <= a <= self.slack and deeper:
                touched = {u for t in added for u in t}
                nxt = sorted(u for u in touched if not frozen[u] and len(vq[u]) != 4)
                key = frozenset(tuple(sorted(t)) for t in added)
            self.undo(token)
            kids.append((e, a, nxt, key, self._metric(nxt) if nxt else np.inf))
        for e, a, *_ in kids:
            if a < 0:
                found.append((a, level + 1, path + [e]))
        if found:
            return True
        order = sorted((k for k in kids if k[2] and k[4] < here), key=lambda k: (k[4], k[1]))
        for e, a, nxt, key, _d in order[:self.beam[min(level, len(self.beam) - 1)]]:
            if found or self._nodes >= self.budget:
                break
            if (key, level) in self._seen:
                continue
            self._seen.add((key, level))
            token, _d, _a = self.apply(e, energy=False)
            self._dfs(nxt, level + 1, a, path + [e], found)
            self.undo(token)
        return bool(found)

    def _targets(self, v: int) -> list[int]:
        m = self.m
        seen, frontier, out = {v}, [v], []
        for r in range(self.rings):
            nxt = []
            for x in frontier:
                for u in m.nbrs(x):
                    if u not in seen:
                        seen.add(u)
                        nxt.append(u)
                        if r >= 2 and m.vq[u] and len(m.vq[u]) != m.ideal[u] and not m.bnd[u]:
                            out.append(u)
            frontier = nxt
        return out[:self.n_targets]

    def visit(self, v: int) -> set[int]:
        m = self.m
        for t in self._targets(v) if m.is_ep(v) else []:
            if not m.is_ep(v):
                break
            self.target = t
            found = self.search(v)
            self.stats["searches"] += 1
            self.stats["found"] += bool(found)
            done = self.commit_first(found)
            if done is not None:
                self.stats["committed"] += 1
                self.lengths[done[1]] += 1
                return done[0]
        return set()


def clean(f, relax: int, walks: bool, args, stats: Counter, lengths: Counter):
    m = f.pipeline_mesh()
    cut, em = lc.prepare(m.points, m.quads, m.region, m.fixed())
    if not len(cut.qs) or not cut.eps.any():
        return m
    floor = max(lc.FLOOR, float(per_quad_scaled_jacobian(cut.pts, cut.qs).min()))
    kw = dict(relax_rings=relax, smooth_iters=10 if relax > 1 else 6)
    s = lc.Search(em, floor=floor, scorer=lc.shipped_scorer(), **kw)
    visit_eps(em, cut.eps, s.visit, 6 * int(cut.eps.sum()))
    if walks:
        w = Walk(em, floor=floor, depth=args.depth, beam=(3, 2, 1), budget=300, **kw)
        w.rings, w.n_targets, w.refused = args.rings, args.targets, s.refused
        for search in (w, s):
            eps = np.array([em.is_ep(i) for i in range(em.n_used)])
            visit_eps(em, eps, search.visit, 6 * int(eps.sum()))
        stats.update(w.stats)
        lengths.update(w.lengths)
    m.points, m.quads, m.region = cut.assemble(em)
    return m


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--depth", type=int, default=10)
    ap.add_argument("--rings", type=int, default=8)
    ap.add_argument("--targets", type=int, default=3)
    args = ap.parse_args()
    from quadfront.bench.suites import heldout

    fronts = [capture(c.domain, c.size, c.name) for c in heldout()]
    for name, relax, walks in (("learned", 1, False), ("learned, relax 2", 2, False),
                               ("learned + walks", 1, True), ("relax 2 + walks", 2, True)):
        rows, stats, lengths, t0 = [], Counter(), Counter(), time.perf_counter()
        for f in fronts:
            m = clean(f, relax, walks, args, stats, lengths)
            m.compact()
            r = report(m.points, m.quads)
            rows.append([r["ep_frac"], r["cep_frac"], r["boundary_irregular_frac"],
                         r["sj_worst"], r["sj_mean"]])
        a = np.mean(rows, axis=0)
        extra = (f"  walks: {stats['found']} of {stats['searches']} searches found a chain, "
                 f"{stats['committed']} committed (lengths {dict(sorted(lengths.items()))})"
                 if walks else "")
        print(f"{name:18s} EP {a[0]:.3%}  close pairs {a[1]:.3%}  boundary irregular "
              f"{a[2]:.3%}  SJ worst {a[3]:.3f} mean {a[4]:.4f}  "
              f"{time.perf_counter() - t0:.1f} s{extra}", flush=True)


if __name__ == "__main__":
    main()
