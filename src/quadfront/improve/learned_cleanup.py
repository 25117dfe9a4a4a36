"""The learned topological clean-up: chains of edits around each EP, searched with a scorer.

The greedy pass (``cleanup``) takes an edit only when it lowers the energy at once, or when a
second one right after it does. Many of the EPs it leaves need more: a 3-5 pair walked several edges
by EP-neutral flips until it meets another EP, a vertex split that hands a 5's extra edge to
a neighbouring 3. This pass searches, around each EP, for *chains* of edits (``edits``: diagonal
collapses, edge flips, vertex splits) in which every edit but the last keeps the energy and
the last lowers it, depth first and up to ``depth`` edits, topologically only; the chains
found are then committed edit by edit with the geometry check of ``Editor.commit`` (the
first chain whose every edit passes is kept). The energy (``EditMesh``) counts interior EPs
(weight ``W_EP``), close EP pairs and boundary vertices off their ideal valence, so EPs are
not just pushed onto the boundary.

The search is only affordable because it is narrow: at each node of the search the candidate
edits are scored by a small network (``policy.cleanup_net``) from their features
(``FEATURES``: the edit's type and energy change, the valences it leaves, the EPs and
boundary within three rings of the EPs it moves, the patch's scaled Jacobian) and only the
best ``beam`` are followed. The network predicts whether the edit starts a chain that ends
in a lower energy; it is trained by expert iteration (``learn.train_cleanup``): wide
searches label the edits they tried, the network learns the labels, and its narrow searches
label the next round's edits.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..quality import boundary_ideal, per_quad_scaled_jacobian
from ._patch import _min_sj_split
from .cleanup import CleanupRegion, reduce_eps
from .edits import EditMesh, Editor, visit_eps

__all__ = ["FEATURES", "FEATURE_SCHEMA", "Search", "reduce_eps_learned", "shipped_scorer"]

FEATURE_SCHEMA = 1
FEATURES = (
    "collapse", "flip", "split", "valence_gain", "delta", "delta_total", "depth_left", "level",
    "touched_ep", "touched_3", "touched_5", "touched_6", "touched_birr", "moved_ep",
    "ep_ring1", "ep_ring2", "ep_ring3", "bnd_ring1", "bnd_ring2", "birr_ring2",
    "sj_removed", "sj_added", "n_removed",
)
"""The features of a candidate edit, in order (``Search.features``)."""

W_EP = 2.0
"""Weight of an interior EP in the energy (a close pair counts 1): an edit may trade a close
pair for one EP fewer."""
W_BOUNDARY = 1.0
"""Weight of a boundary vertex off its ideal valence."""

FLOOR = 0.5
"""An edit's patch keeps a scaled Jacobian of at least min(max(FLOOR, the mesh's worst),
the patch's worst before): the pass never lowers the mesh's worst quad."""
DEPTH = 4
"""Edits in a chain at most."""
BEAM = (4, 3, 2, 2)
"""Candidates followed at each level of the search (the root first)."""
BUDGET = 60
"""Candidates applied (topologically) per search at most."""
THRESHOLD = -1.0
"""EP-neutral candidates the scorer gives a lower logit are not followed."""
FOUND = 1
"""The search stops after this many chains that lower the energy (the shortest first)."""
REACH = 4
"""An EP with no other irregular vertex within this many rings is not searched around."""
GREEDY_FIRST = False
"""Whether the greedy pass (``cleanup.reduce_eps``) runs first and the chains are searched only
around the EPs it leaves. Not by default: on the validation domains of ``train cleanup`` the
chains alone leave fewer EPs (docs/learning.md); the scorer's training rows are made that
way (``train_cleanup.Args.greedy_first``)."""
RETRIES = 3
"""Searches around one EP when every chain found fails the geometry check (the failing edits
are left out of the next search)."""


class Search(Editor):
    """Chains of edits around an EP: EP-neutral edits followed by one that lowers the energy.

    ``scorer``: a ``policy.cleanup_net.CleanupScorer``; without it candidates are followed in
    order of their valence gain (the teacher's order). ``record``: a list that receives, per
    search node, (features of the EP-neutral candidates followed below it, 1 where one started
    a chain that lowered the energy, else 0): the training rows. ``slack``: chains may also
    pass through edits that raise the energy by at most this much (0: EP-neutral only).
    ``relax_rings``, ``smooth_iters``: a committed edit's patch is smoothed over the free
    vertices within this many rings of its new quads, this many sweeps, before it is judged
    (``Editor.commit``).
    """

    def __init__(self, m: EditMesh, *, floor: float = 0.5, mean_drop: float = 0.02,
                 smooth_iters: int = 6, relax_rings: int = 1, depth: int = DEPTH, beam=BEAM,
                 budget: int = BUDGET, found: int = FOUND, scorer=None, record: list | None = None,
                 threshold: float = THRESHOLD, slack: float = 0.0):
        super().__init__(m, floor, mean_drop, smooth_iters, splits=True,
                         relax_rings=relax_rings)
        self.slack = slack
        self.depth = depth
        self.beam = tuple(beam) if beam is not None else None
        self.budget = budget
        self.max_found = found
        self.scorer = scorer
        self.record = record
        self.threshold = threshold

    # --------------------------------------------------------------- features
    def features(self, edit: tuple, delta: float, acc: float, added: list[list[int]],
                 level: int, touched: set[int] | None = None) -> list[float]:
        """The ``FEATURES`` of ``edit`` just applied (``added`` its quads, ``touched`` their
        vertices)."""
        m = self.m
        vq, bnd, ideal = m.vq, m.bnd, m.ideal
        kind = edit[4]
        if touched is None:
            touched = {u for t in added for u in t}  # all on a quad: the added ones
        ep = n3 = n5 = n6 = birr = 0
        moved = []
        for u in touched:
            k = len(vq[u])
            if bnd[u]:
                birr += k != ideal[u]
                continue
            if k != ideal[u]:
                ep += 1
                n3 += k == 3
                n5 += k == 5
                n6 += k >= 6
                moved.append(u)
        rings = self._rings(moved, touched)
        old = self._old_quads
        sj_removed, sj_added = _min_sj_split(m.p, np.array(old + added, np.int64).reshape(-1, 4),
                                             len(old))
        return [kind == "ep_collapse", kind == "ep_flip", kind == "ep_split", edit[0], delta,
                acc, self.depth - level - 1, level, ep, n3, n5, n6, birr, len(moved),
                *rings, sj_removed, sj_added, len(edit[1])]

    def _rings(self, centres: list[int], touched: set[int]) -> list[int]:
        """EPs at ring 1, 2, 3 of ``centres`` (beyond ``touched``), boundary vertices at ring
        1, 2 and boundary vertices off their ideal within ring 2."""
        m = self.m
        q, vq, bnd, ideal = m.q, m.vq, m.bnd, m.ideal
        seen = set(touched) | set(centres)
        frontier = list(centres)
        ep = [0, 0, 0]
        bnd_n = [0, 0]
        birr = 0
        for r in range(3):
            nxt = []
            for v in frontier:
                for i in vq[v]:  # v's neighbours (they have quads): the order does not matter
                    t = q[i]
                    k = t.index(v)
                    for u in (t[k - 3], t[k - 1]):
                        if u in seen:
                            continue
                        seen.add(u)
                        nxt.append(u)
                        if bnd[u]:
                            if r < 2:
                                bnd_n[r] += 1
                                birr += len(vq[u]) != ideal[u]
                        elif len(vq[u]) != ideal[u]:
                            ep[r] += 1
            frontier = nxt
        return [*ep, *bnd_n, birr]

    # --------------------------------------------------------------- search
    def _children(self, front: list[int]) -> list[tuple]:
        out = []
        keys = set()
        m = self.m
        memo: dict = {}  # the flips of each edge: the mesh is the same for every u
        for u in front:
            if not m.vq[u] or not m.is_ep(u):
                continue
            for e in self.candidates(u, 0, memo):
                key = (e[4], tuple(e[1]), e[3], e[5])
                if key not in keys and self.key(e) not in self.refused:
                    keys.add(key)
                    out.append(e)
        return out

    def search(self, v: int) -> list[tuple[float, int, list[tuple]]]:
        """The chains found around EP v: (energy change, length, edits), best first."""
        self._nodes = 0
        self._seen: set = set()
        found: list = []
        self._dfs([v], 0, 0.0, [], found)
        found.sort(key=lambda x: (x[0], x[1]))
        return found

    def _dfs(self, front: list[int], level: int, acc: float, path: list, found: list) -> bool:
        """Expand one node; True if some chain below it lowered the energy."""
        m = self.m
        vq, frozen = m.vq, m.frozen
        kids = []
        want = self.scorer is not None or self.record is not None
        deeper = level + 1 < self.depth
        parts: dict = {}  # the energy's parts of the node's mesh (each child is undone)
        # once this node's children have lowered the energy max_found times, none of them is
        # followed (nor recorded): the later ones need no features
        short = self.max_found - len(found)
        for e in self._children(front):
            if self._nodes >= self.budget:
                break
            self._nodes += 1
            token, d, added = self.apply(e, parts)
            a = acc + d
            f = nxt = key = None
            if a < 0:
                short -= 1
            elif deeper and a <= self.slack and short > 0:  # may be followed
                touched = {u for t in added for u in t}  # all on a quad: the added ones
                if want:
                    self._old_quads = [t for t, _r in token[2]]  # the removed quads
                    f = self.features(e, d, a, added, level, touched)
                nxt = sorted(u for u in touched if not frozen[u] and len(vq[u]) != 4)  # EPs
                key = frozenset(tuple(sorted(t)) for t in added)
            self.undo(token)
            kids.append([e, d, a, f, nxt, key, False, False])
        if not kids:
            return False
        for k in kids:  # chains of one more edit that lower the energy: found at once
            if k[2] < 0:
                found.append((k[2], level + 1, path + [k[0]]))
                k[6] = True
        # EP-neutral candidates are followed (with ``slack``, also those that raise the
        # energy by at most that much, the smallest rise first)
        order = [k for k in kids if 0 <= k[2] <= self.slack and level + 1 < self.depth]
        if len(found) >= self.max_found or self._nodes >= self.budget:
            order = []  # none is followed
        if self.slack:
            order.sort(key=lambda k: k[2])
        if self.scorer is not None and order:
            s = self.scorer.logits(np.array([k[3] for k in order], np.float64))
            idx = np.argsort(-s, kind="stable")
            order = [order[i] for i in idx if s[i] >= self.threshold]
        else:
            order.sort(key=lambda k: (k[2], k[0][0]))
        if self.beam is not None:
            order = order[:self.beam[min(level, len(self.beam) - 1)]]
        for k in order:
            if len(found) >= self.max_found or self._nodes >= self.budget:
                break
            if (k[5], level) in self._seen or not k[4]:
                continue
            self._seen.add((k[5], level))
            token, _d, _added = self.apply(k[0], energy=False)
            k[6] = self._dfs(k[4], level + 1, k[2], path + [k[0]], found)
            k[7] = True
            self.undo(token)
        if self.record is not None:  # the rows: the EP-neutral candidates searched below
            tried = [k for k in kids if k[7]]
            if tried:
                self.record.append((np.array([k[3] for k in tried], np.float32),
                                    np.array([k[6] for k in tried], np.float32)))
        return any(k[6] for k in kids)

    def lonely(self, v: int, rings: int = REACH) -> bool:
        """No irregular vertex (interior EP or boundary vertex off its ideal) but v within
        ``rings`` rings of v."""
        m = self.m
        q, vq, ideal = m.q, m.vq, m.ideal
        seen = {v}
        frontier = [v]
        for _ in range(rings):
            nxt = []
            for x in frontier:
                for i in vq[x]:  # x's neighbours (they have quads): the order does not matter
                    t = q[i]
                    k = t.index(x)
                    u = t[k - 3]
                    if u not in seen:
                        if len(vq[u]) != ideal[u]:
                            return False
                        seen.add(u)
                        nxt.append(u)
                    u = t[k - 1]
                    if u not in seen:
                        if len(vq[u]) != ideal[u]:
                            return False
                        seen.add(u)
                        nxt.append(u)
            frontier = nxt
        return True

    def visit(self, v: int) -> set[int]:
        """Search around EP v and commit the first chain whose every edit passes the geometry
        check; the vertices to revisit (empty: nothing done)."""
        m = self.m
        if self.lonely(v):
            return set()
        for _ in range(RETRIES):
            if not m.is_ep(v):
                return set()
            found = self.search(v)
            if not found:
                return set()
            done = self.commit_first(found)
            if done is not None:
                return done[0]
        return set()

    def commit_first(self, found: list) -> tuple[set[int], int] | None:
        """Commit the first of the ``found`` chains whose every edit passes the geometry
        check, edit by edit (a chain that fails part way is taken back): (the vertices to
        revisit, its length), or None."""
        for _a, _n, chain in found:
            tokens = []
            for k, edit in enumerate(chain):
                token = self.commit(edit, neutral=k < len(chain) - 1)
                if not token:
                    break
                tokens.append(token)
            if len(tokens) == len(chain):
                out: set[int] = set()
                for t in tokens:
                    out |= self.revisit(t[-1])
                return out, len(chain)
            for t in reversed(tokens):
                self.take_back(t)
        return None


@lru_cache(maxsize=1)
def shipped_scorer():
    """The scorer of ``policy/weights/cleanup.npz`` (loaded once)."""
    from ..policy.cleanup_net import load_scorer

    return load_scorer(None, FEATURE_SCHEMA, len(FEATURES))


def prepare(points, quads, region, fixed, spare: int | None = None):
    """(the ``CleanupRegion``, its ``EditMesh`` with the extended energy) of a mesh."""
    cut = CleanupRegion(points, quads, region, fixed)
    n = len(cut.pts)
    frozen = cut.frozen | cut.outer
    ideal = np.full(n, 4, np.int64)
    qs = cut.qs
    if len(qs):
        from ..quality import _corner_angles, _corners

        # only the quads of frozen vertices: their angle sums are the same (same order)
        fq = qs[cut.frozen[qs].any(axis=1)]
        cross, dot, _len = _corners(cut.pts, fq)
        angle = np.bincount(fq.ravel(), weights=_corner_angles(cross, dot).T.ravel(),
                            minlength=n)
        ideal = np.where(cut.frozen, boundary_ideal(angle), 4)
    inside = cut.inside
    if spare is None:
        spare = 2 * int(cut.eps.sum()) + 16
    m = EditMesh(cut.pts, qs[inside], cut.reg[inside], frozen, cut.outer, ideal=ideal,
                 boundary=cut.on_boundary, w_ep=W_EP, w_boundary=W_BOUNDARY, spare=spare)
    return cut, m


def reduce_eps_learned(points: np.ndarray, quads: np.ndarray, region: np.ndarray | None = None,
                       fixed: np.ndarray | None = None, *, scorer=None, record=None,
                       depth: int = DEPTH, beam=BEAM, budget: int = BUDGET,
                       found: int = FOUND, threshold: float = THRESHOLD,
                       max_edits: int | None = None, slack: float = 0.0,
                       greedy_first: bool = GREEDY_FIRST
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, int]]:
    """The learned clean-up (module docstring): chains of edits around each EP, searched
    with ``scorer`` (None: the teacher's order), after the greedy pass when ``greedy_first``.
    Same arrays in and out as ``cleanup.reduce_eps``; new vertices of splits are appended to
    the points."""
    counts = {"ep_collapse": 0, "ep_flip": 0, "ep_split": 0}
    if greedy_first and len(np.asarray(quads).reshape(-1, 4)):
        points, quads, region, first = reduce_eps(points, quads, region, fixed)
        for k, v in first.items():
            counts[k] += v
    cut, m = prepare(points, quads, region, fixed)
    eps = cut.eps
    if not len(cut.qs) or not eps.any():
        return cut.pts, cut.qs, cut.reg, counts
    worst = float(per_quad_scaled_jacobian(cut.pts, cut.qs).min())
    s = Search(m, floor=max(FLOOR, worst), depth=depth, beam=beam, budget=budget, found=found,
               scorer=scorer, record=record, threshold=threshold, slack=slack)
    limit = max_edits if max_edits is not None else 6 * int(eps.sum())
    visit_eps(m, eps, s.visit, limit)
    pts, out_q, out_r = cut.assemble(m)
    for k, v in s.counts.items():
        counts[k] = counts.get(k, 0) + v
    return pts, out_q, out_r, counts
