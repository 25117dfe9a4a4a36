"""Layer heights: the nominal stack, a stack thinned to fit its room, the grading of neighbouring
stacks along the boundary, and the heights measured on a mesh.

Where the quads are too thin for the whole stack it is thinned, the growth first and then the
first height, and a warning names the place: a layer cannot stop in the middle of a loop
without breaking conformity, so the count of layers is kept.
"""
from __future__ import annotations

import heapq
from typing import Any

import numpy as np

from ..topology import edge_keys
from .common import fmt_xy

#: Stack heights of neighbouring boundary vertices differ by at most this factor.
GRADING = 1.5


def stack_height(n_layers: int, thickness: float, growth: float) -> float:
    """Total height ``T (G^N - 1) / (G - 1)`` of ``N`` layers (``N T`` when ``G`` is 1)."""
    if abs(growth - 1.0) < 1e-12:
        return n_layers * thickness
    return thickness * (growth ** n_layers - 1.0) / (growth - 1.0)


def nominal_heights(n_layers: int, thickness: float, growth: float) -> np.ndarray:
    """Cumulative heights ``(N + 1,)`` of the layer lines: ``0, T, T + T G, ...``."""
    cum = np.cumsum(thickness * growth ** np.arange(n_layers))
    return np.concatenate([[0.0], cum])


def fitted_stack(room: float, nominal: np.ndarray, N: int, T: float, G: float
                 ) -> tuple[np.ndarray, tuple[float, float, float] | None]:
    """Cumulative heights ``(N + 1,)`` within ``room``: nominal if it fits, else with the
    growth lowered (first height kept), else the nominal stack scaled down (growth kept).
    The second value is ``(room, first height, growth)`` when thinned."""
    nom = nominal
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


def graded(room: dict[int, float], edges: set[tuple[int, int]]) -> dict[int, float]:
    """Room limited so neighbouring stacks along the layered ``edges`` differ by at most
    `GRADING`."""
    nbr: dict[int, list[int]] = {}
    for a, b in edges:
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


def thinning_warnings(thinned: dict[int, tuple[float, float, float]],
                      edges: set[tuple[int, int]], pts: np.ndarray, T: float,
                      nominal: np.ndarray, N: int) -> list[str]:
    """One line per run of boundary vertices (along the layered ``edges``) where the stack had to be
    thinned; ``thinned`` is `fitted_stack`'s second value per vertex."""
    if not thinned:
        return []
    nbr: dict[int, list[int]] = {}
    for a, c in edges:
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
        if first < T * (1.0 - 1e-9):
            how = f"first height lowered to {first:.3g}"
        else:
            how = f"first height kept, growth lowered to {g:.3g}"
        lines.append(
            f"layers thinned at {len(group)} boundary vertices near {fmt_xy(pts[worst])}: "
            f"room for a stack of {room:.3g} of the {nominal[-1]:.3g} asked for "
            f"{N} layers; {how}")
    return lines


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
    _, side_a, side_b = edge_keys(qs, n)
    keys = side_a * n + side_b                      # directed: quad side a -> b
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
