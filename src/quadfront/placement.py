"""Seeds along the chains of a seeded boundary: at equal steps of the integral of 1/s, through
pinned input vertices (``fidelity.pin_steps``), and how far each seed edge runs from the input
vertices it skips (``off_tolerance``).

The functions take ``seeding._Boundary`` after its sizes and edge counts are fixed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quadfront.fidelity import Tolerance, chord_deviation, pin_steps

__all__ = ["Seeds", "coarse_vertices", "off_tolerance", "place"]


@dataclass
class Seeds:
    """Boundary seeds of a domain and the front loops of every region made from them."""

    points: np.ndarray
    """(n, 2) float64, every boundary seed once (seeds of shared curves appear once)."""
    loops: list[list[np.ndarray]]
    """loops[r][0]: region r's exterior as CCW seed ids; loops[r][1:]: its holes, CW."""
    corner: np.ndarray
    """(n,) bool: an input vertex kept as a chain break (turn > 30 deg, or a junction of
    curves); pinned input vertices are seeds too, inside their chain."""
    size: np.ndarray
    """(n,) float64: the local seed size s(i) of eq. 1 (after bounds, gradation, rounding)."""
    boundary_tag: dict[tuple[int, int], str]
    """(min id, max id) of each boundary edge -> "outer", "hole" or "shared"."""
    deviation: float = 0.0
    """Largest distance of a skipped input vertex from its seed edge (domain units)."""
    kept_for_tolerance: int = 0
    """Input vertices kept (as corners or seeds) to stay within the boundary tolerance."""


def _pins(b, pins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extended positions of the pinned input vertices strictly inside owner chains, and
    their chain, ordered by chain then position."""
    pos, rep = b._chain_positions(b.owner)
    inside = (pos != b.cs[b.owner][rep]) & (pos != b.ce[b.owner][rep])
    sel = inside & pins[b.gv_ext[pos]]
    return pos[sel], rep[sel]


def _chords(b) -> tuple[np.ndarray, ...]:
    """Every input vertex strictly inside an owner chain with the seed edge that skips it:
    (extended position, index of the seed before it, seed ids / coordinates / sizes of
    the placed seeds in chain order)."""
    bgv, off, c, inner_xy, inner_size, inner_u = b._placed
    o, n = b.owner, b.chain_edges
    start_id = np.searchsorted(bgv, b.gv_ext[b.cs[o]])
    end_id = np.searchsorted(bgv, b.gv_ext[b.ce[o]])
    nb = len(bgv)
    # seeds of each chain in order: start, inner ..., end; chains by start position
    order = np.argsort(b.cs[o], kind="stable")
    cnt = n[order] + 1
    base = np.cumsum(cnt) - cnt
    k = np.repeat(order, cnt)
    i = np.arange(cnt.sum()) - np.repeat(base, cnt)
    inner_i = off[k] + i - 1
    mid = (i > 0) & (i < n[k])
    ids = np.where(i == 0, start_id[k], np.where(mid, nb + np.maximum(inner_i, 0),
                                                   end_id[k]))
    u = np.where(i == 0, b.cs[o][k], np.where(mid, 0.0, b.ce[o][k])).astype(float)
    u[mid] = inner_u[inner_i[mid]]
    xy = np.where(i[:, None] == 0, b.xy[b.gv_ext[b.cs[o][k]]],
                  b.xy[b.gv_ext[b.ce[o][k]]])
    xy[mid] = inner_xy[inner_i[mid]]
    size = np.where(i == 0, b.s_v[b.gv_ext[b.cs[o][k]]],
                    b.s_v[b.gv_ext[b.ce[o][k]]])
    size[mid] = inner_size[inner_i[mid]]
    pos, rep = b._chain_positions(o)
    inside = (pos != b.cs[o][rep]) & (pos != b.ce[o][rep])
    pos = pos[inside]
    before = np.searchsorted(u, pos, side="right") - 1
    return pos, before, ids, xy, size


def off_tolerance(b, tolerance: Tolerance, min_size: float = 0.0, area_budget: float = np.inf,
                  max_size: float = np.inf) -> np.ndarray:
    """Global ids of the input vertices to pin: of each seed edge farther than the
    tolerance (at the edge's length clipped to [``min_size``, ``max_size``]) from an input
    vertex it skips,
    the farthest such vertex; and the same of the edges cutting off the most area (between the
    edge and the input boundary it skips) while their total exceeds ``area_budget``."""
    pos, before, _, xy, _ = _chords(b)
    if not len(pos):
        b.deviation = 0.0
        return pos
    p = b.xy[b.gv_ext[pos]]
    d = chord_deviation(p, xy[before], xy[before + 1])
    b.deviation = float(d.max())
    chord = np.linalg.norm(xy[before + 1] - xy[before], axis=1)
    # coordinates carry half an ulp of their magnitude: no pin for less than that (as the
    # validator's frame)
    rounding = 4.0 * np.finfo(np.float64).eps * float(np.abs(b.xy).max())
    bad = d > np.maximum(tolerance.at(np.clip(chord, min_size, max_size)), rounding)
    if np.isfinite(area_budget):
        # each edge's cut: the fan from its first seed over the vertices it skips
        same = np.r_[before[1:] == before[:-1], False]
        nxt = np.where(same[:, None], np.roll(p, -1, axis=0), xy[before + 1])
        u, w = p - xy[before], nxt - xy[before]
        cut = np.zeros(len(xy))
        np.add.at(cut, before, 0.5 * (u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]))
        # (edges shorter than twice the size floor are as fine as the seeder goes)
        seg = np.linalg.norm(xy[1:] - xy[:-1], axis=1)
        cut = np.abs(cut) * (np.r_[seg, 0.0] >= 2 * min_size)
        if cut.sum() > area_budget:
            worst = np.argsort(-cut)
            over = np.cumsum(cut[worst]) - cut[worst] < cut.sum() - area_budget
            chosen = np.zeros(len(xy), dtype=bool)
            chosen[worst[over]] = True
            is_max = d >= np.maximum.reduceat(d, np.r_[0, np.flatnonzero(~same[:-1]) + 1])[
                np.cumsum(np.r_[0, ~same[:-1]])]
            bad |= chosen[before] & is_max
    if not bad.any():
        return np.zeros(0, np.int64)
    pos, before, d = pos[bad], before[bad], d[bad]
    order = np.lexsort((-d, before))
    first = np.r_[True, np.diff(before[order]) != 0]
    return np.unique(b.gv_ext[pos[order][first]])


def place(b, n_regions: int, pins: np.ndarray | None = None) -> Seeds:
    """Seeds at equal steps of integral 1/s on each owner chain (through the pinned input
    vertices, ``fidelity.pin_steps``); loops of every ring."""
    o = b.owner
    layouts: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    if pins is not None:
        pinned_at, pinned_chain = _pins(b, pins)
        cut = np.flatnonzero(np.diff(pinned_chain)) + 1
        for at, k in (zip(np.split(pinned_at, cut), pinned_chain[np.r_[0, cut]].tolist())
                      if len(pinned_at) else ()):
            layouts[k] = pin_steps(b.phi_before[b.cs[o[k]]], b.phi_before[b.ce[o[k]]],
                                   b.phi_before[at])
            b.chain_edges[k] = len(layouts[k][0]) + 1
    n = b.chain_edges
    # Break seeds (corners, junctions, starts of closed curves) first, by global vertex id.
    bgv = np.unique(b.gv_ext[b.cs])
    nb = len(bgv)
    inner = n - 1
    off = np.cumsum(inner) - inner
    c = np.repeat(np.arange(len(o)), inner)
    j = np.arange(inner.sum()) - off[c] + 1
    scale = b.chain_phi / n
    tau = b.phi_before[b.cs[o]][c] + scale[c] * j
    snap = snap_at = np.zeros(0, np.int64)
    if layouts:
        snaps = []
        for k, (steps, idx) in layouts.items():
            tau[off[k]: off[k] + n[k] - 1] = steps
            snaps.append(off[k] + idx - 1)
        snap, snap_at = np.concatenate(snaps), pinned_at
    phi_end = b.phi_before + b.phi
    q = np.searchsorted(phi_end, tau, side="left")
    q = np.clip(q, b.cs[o][c], b.ce[o][c] - 1)
    local_phi = np.clip(tau - b.phi_before[q], 0.0, b.phi[q])
    length, s0, ds = b.seglen_ext[q], b.s0[q], b.ds[q]
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(np.abs(ds) > 1e-12 * s0,
                     s0 * np.expm1(local_phi * ds / length) / ds, local_phi * s0 / length)
    f = np.clip(np.nan_to_num(f), 0.0, 1.0)
    pa = b.xy[b.gv_ext[q]]
    pb = b.xy[b.gv_ext[q + 1]]
    inner_xy = pa + f[:, None] * (pb - pa)
    inner_size = (s0 + f * ds) * (b.chain_phi / n)[c]
    inner_u = q + f
    inner_xy[snap] = b.xy[b.gv_ext[snap_at]]
    inner_u[snap] = snap_at
    b._placed = (bgv, off, c, inner_xy, inner_size, inner_u)

    points = np.concatenate((b.xy[bgv], inner_xy))
    corner = np.concatenate((b.corner_v[bgv], np.zeros(len(inner_xy), dtype=bool)))
    size = np.concatenate((b.s_v[bgv], inner_size))

    # Loops: each chain occurrence contributes its start seed and the owner's interior
    # seeds, forwards or backwards.
    ch = b.chain
    n_occ = n[ch]
    rep = np.repeat(np.arange(len(ch)), n_occ)
    k = np.arange(n_occ.sum()) - np.repeat(np.cumsum(n_occ) - n_occ, n_occ)
    start_id = np.searchsorted(bgv, b.gv_ext[b.cs])
    interior = nb + off[ch][rep] + np.where(b.forward[rep], k - 1, n_occ[rep] - 1 - k)
    ids = np.where(k == 0, start_id[rep], interior).astype(np.int64)
    ring = b.ring_of_ext[b.cs][rep]
    shared = b.shared[ch][rep]
    tag = np.where(shared, 2, np.where(b.ring_index[ring] == 0, 0, 1))
    first = np.concatenate(([0], np.flatnonzero(np.diff(ring)) + 1))
    last = np.concatenate((first[1:], [len(ids)])) - 1
    nxt = np.arange(1, len(ids) + 1)
    nxt[last] = first
    lo, hi = np.minimum(ids, ids[nxt]), np.maximum(ids, ids[nxt])

    loops: list[list[np.ndarray]] = [[] for _ in range(n_regions)]
    for r, loop in enumerate(np.split(ids, first[1:])):
        loops[b.region[r]].append(loop)
    boundary_tag: dict[tuple[int, int], str] = {}
    for value, name in enumerate(("outer", "hole", "shared")):
        m = tag == value
        boundary_tag.update(dict.fromkeys(zip(lo[m].tolist(), hi[m].tolist()), name))
    return Seeds(points=points, loops=loops, corner=corner, size=size,
                 boundary_tag=boundary_tag)


def coarse_vertices(b, ratio: float) -> np.ndarray:
    """(global vertices,) bool: both edges at the vertex at least ``ratio`` x its size."""
    short = np.minimum(b.seglen, b.seglen[b.prv]) < ratio * b.s_v[b.gv]
    coarse = np.ones(len(b.xy), dtype=bool)
    coarse[b.gv[short]] = False
    return coarse
