"""Where the stacks go: the rays of layer vertices leaving each layered boundary vertex, and how
tall a stack fits there.

A ray lies on a mesh edge leaving the boundary vertex into the interior and leans toward the
averaged inward normal. Where the boundary is nearly straight, all the interior edges of a
vertex share one ray and the quads between them only have their corner moved up the stack
(merged (b): one EP instead of two per (b)); sliver quads at sharper corners are merged the same
way rather than split. Where a selected chain ends, its last ray runs along the unselected
boundary edge (its layer vertices lie on the boundary polyline).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .common import MIN_SCALED_JACOBIAN, rot, unit
from .selection import Selection

#: The stack may use at most this fraction of the room along a ray (of half the edge when both
#: ends of the edge carry a stack).
ROOM_FRACTION = 0.7
#: Where the domain's inner angle at a boundary vertex is at most this, all its interior edges
#: share one stack (merged template (b): one EP of valence 3 + k instead of two per (b) quad:
#: (b)'s valence-3 vertex and its raised opposite vertex); sharper reflex corners get (b).
MERGE_MAX_ANGLE = math.radians(250.0)
#: A quad narrower than this at a boundary vertex is not split by template (b): the stacks on
#: its two sides merge (its corner moves up the stack), within groups spanning twice this.
MERGE_SLIVER = math.radians(30.0)

# A ray turns from its mesh edge toward the boundary normal by at most this fraction of the
# angle of the quad it turns into: more into a template-(a) quad, less into or away from a (b).
_TURN_A = 0.45
_TURN_B = 0.2


@dataclass
class Ray:
    """One stack of layer vertices from ``a``, at ``a + H_i * s * u``, on the edges from ``a``
    to each of ``ws`` (several for a merged template (b)); ``turns`` are the angles between
    ``u`` and those edges."""

    ws: tuple[int, ...]
    u: np.ndarray
    s: float
    on_boundary: bool
    turns: tuple[float, ...]


def groups(sel: Selection, a: int) -> list[list[int]]:
    """The interior edges of ``a`` (fan indices ``1 .. k``) grouped into shared stacks.

    Near a straight boundary all of them share one stack (merged (b)): the quads between
    them keep their shape and only their corner moves up the stack, adding one EP in all
    instead of template (b)'s two per quad. At sharper corners each edge gets its own stack
    and template (b) wraps the layers around the corner, except across sliver quads, which
    are merged with their neighbours (no sliver is split further)."""
    fan = sel.fans[a]
    phi = fan.angles
    k = len(fan.quads) - 1
    if k == 0:
        return []
    if sel.out_sel(a) and sel.in_sel(a) and phi[-1] <= MERGE_MAX_ANGLE:
        return [list(range(1, k + 1))]
    out = [[1]]
    for j in range(1, k):
        thin = phi[j + 1] - phi[j] < MERGE_SLIVER
        if thin and phi[j + 1] - phi[out[-1][0]] <= 2.0 * MERGE_SLIVER:
            out[-1].append(j + 1)
        else:
            out.append([j + 1])
    return out


def rays_at(sel: Selection, a: int, straight: float) -> list[Ray]:
    """The rays of ``a``: one per group of interior edges, and one on the boundary edge
    where a layered chain ends. A ray leans from its edges toward the boundary normal (the
    bisector when it serves both boundary edges); ``straight`` in [0, 1] blends it back to
    its edge (the middle of its edges)."""
    fan = sel.fans[a]
    phi = fan.angles
    k = len(fan.quads) - 1
    theta = phi[-1]
    out_sel, in_sel = sel.out_sel(a), sel.in_sel(a)
    pa = sel.pts[a]
    rays = []
    for group in groups(sel, a):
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
        rays.append(Ray(tuple(fan.spokes[j] for j in group), rot(fan.e0, use), s, False,
                        tuple(use - phi[j] for j in group)))
    if out_sel and not in_sel:
        s = 1.0 / math.sin(theta) if k == 0 else 1.0
        rays.append(Ray((fan.spokes[-1],), unit(sel.pts[fan.spokes[-1]] - pa), s, True,
                        (0.0,)))
    if in_sel and not out_sel:
        s = 1.0 / math.sin(theta) if k == 0 else 1.0
        rays.append(Ray((fan.spokes[0],), fan.e0.copy(), s, True, (0.0,)))
    return rays


def room_at(sel: Selection, a: int, rays: dict[int, list[Ray]], active: set[int]) -> float:
    """The tallest stack that fits at ``a``: a fraction of the room along each ray, then
    for each quad around ``a`` the height at which what remains of it (after the layer
    cells, with the neighbours' stacks as tall) is still convex."""
    pa = sel.pts[a]
    fan = sel.fans[a]
    room = math.inf
    by_w = {w: r for r in rays[a] for w in r.ws}
    for r in rays[a]:
        for w, turn in zip(r.ws, r.turns, strict=True):
            share = 0.5 if w in active else 1.0
            length = math.hypot(*(sel.pts[w] - pa)) * max(math.cos(turn), 0.3)
            room = min(room, ROOM_FRACTION * share * length / r.s)
    for j, q in enumerate(fan.quads):
        lo, hi = by_w.get(fan.spokes[j]), by_w.get(fan.spokes[j + 1])
        if lo is None and hi is None:                  # template (c)/(d) at a
            c = sel.qs[q].tolist()
            opposite = sel.pts[c[(c.index(a) + 2) % 4]] - pa
            half = 0.5 * fan.angles[-1]
            bis = rot(fan.e0, half)
            room = min(room, ROOM_FRACTION * float(opposite @ bis) * math.sin(half))
            continue
        rest = _remainders(sel, a, q, lo, hi, rays)
        if rest is None or _convex(rest(room)):
            continue
        lo_h, hi_h = 0.0, room
        for _ in range(14):
            mid = 0.5 * (lo_h + hi_h)
            if _convex(rest(mid)):
                lo_h = mid
            else:
                hi_h = mid
        room = min(room, ROOM_FRACTION * lo_h)
    return max(room, 0.0)


def _remainders(sel: Selection, a: int, q: int, lo: Ray | None, hi: Ray | None,
                rays: dict[int, list[Ray]]) -> Callable[[float], list[np.ndarray]] | None:
    """What remains of quad ``q`` once stacks of height ``H`` are cut out at ``a`` (and at
    the other end of its layered edge), as a function of ``H``."""
    c = sel.qs[q].tolist()
    j = c.index(a)
    P = [sel.pts[v] for v in c]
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
    k = j if (c[j], c[(j + 1) % 4]) in sel.edges else (j - 1) % 4
    u, w = c[k], c[(k + 1) % 4]
    tu, tw = tip(u, c[k - 1]), tip(w, c[(k + 2) % 4])
    if tu is None or tw is None:
        return None
    pu, pw = P[k], P[(k + 1) % 4]
    px, py = P[(k + 2) % 4], P[k - 1]
    return lambda H: [[pu + H * tu, pw + H * tw, px, py]]


def _convex(quads: list[list[np.ndarray]]) -> bool:
    """Every corner of every quad strictly convex (scaled Jacobian above the minimum)."""
    for quad in quads:
        for k in range(4):
            e1 = quad[(k + 1) % 4] - quad[k]
            e2 = quad[k - 1] - quad[k]
            cross = e1[0] * e2[1] - e1[1] * e2[0]
            if cross <= MIN_SCALED_JACOBIAN * math.hypot(*e1) * math.hypot(*e2):
                return False
    return True
