"""Rings and domains built from formulas or a seeded generator, shared by the shipped examples
(``examples/make_examples.py``), the benchmark suites (``bench``) and the training domains
(``learn.data``).

Every builder is deterministic: the same arguments (and generator state) give bitwise the
same coordinates.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from quadfront.domain import Domain, load

__all__ = ["GEAR_TOOTH", "circle", "gear", "paper_polygon"]

#: A gear tooth, one pitch long: (fraction of the pitch, on the tip circle?) of each vertex, from
#: the root arc up the rising flank to the tip arc and down the falling flank.
GEAR_TOOTH: tuple[tuple[float, bool], ...] = (
    (0.0, False), (0.25, False), (0.38, True), (0.62, True), (0.75, False))


def circle(center: Sequence[float], radius: float, n: int, clockwise: bool = False) -> np.ndarray:
    """``n`` points on a circle as an open ring ``(n, 2)``, the first at angle 0."""
    t = 2.0 * np.pi * np.arange(n) / n
    if clockwise:
        t = -t
    return np.column_stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)])


def gear(teeth: int = 28, tip: float = 1.0, root: float = 0.88, bore: float = 0.35,
         holes: int = 0, tooth: Sequence[tuple[float, bool]] = GEAR_TOOTH) -> Domain:
    """A spur gear with trapezoidal teeth, a central bore and ``holes`` lightening holes.

    ``tooth`` lists the vertices of one tooth (see `GEAR_TOOTH`), on the ``tip`` circle or on
    the ``root`` circle; the bore (radius ``bore``) has 48 segments, the lightening holes 32,
    centred between the bore and the root.
    """
    pitch = 2.0 * np.pi / teeth
    pts = np.array([((tip if on_tip else root) * np.cos((i + f) * pitch),
                     (tip if on_tip else root) * np.sin((i + f) * pitch))
                    for i in range(teeth) for f, on_tip in tooth])
    rings = [pts, circle((0.0, 0.0), bore, 48, clockwise=True)]
    mid = 0.5 * (bore + root)
    for j in range(holes):
        a = 2.0 * np.pi * (j + 0.5) / holes
        rings.append(circle((mid * np.cos(a), mid * np.sin(a)), 0.3 * (root - bore), 32,
                            clockwise=True))
    return load(rings)


def _cross_any(a: np.ndarray, p: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """For each candidate p[i]: does segment a-p[i] (a (2,) or (T, 2)) touch any segment c[j]-d[j]?"""
    if len(c) == 0:
        return np.zeros(len(p), bool)
    a = np.broadcast_to(a, p.shape)[:, None, :]
    q = p[:, None, :]
    c = c[None]
    d = d[None]

    def orient(u, v, w):
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (
            w[..., 0] - u[..., 0])
    return ((orient(a, q, c) * orient(a, q, d) <= 0) & (orient(c, d, a) * orient(c, d, q) <= 0)).any(1)


def paper_polygon(rng: np.random.Generator, n: int | None = None, tries: int = 256) -> np.ndarray:
    """The paper's random polygon: n points in the unit square joined in order without crossings.

    A point whose segment to the previous one crosses an earlier segment (or, for
    the last points, whose closing segment would) is re-drawn, ``tries`` draws at
    a time; when none fits, the walk backs up (further after repeated dead ends:
    it can trap itself in a pocket of its own path). The last sixth of the
    points must each see the first point, so a long walk cannot box itself in.
    """
    if n is None:
        n = 2 * int(rng.integers(2, 51))
    pts = [rng.random(2)]
    fails = streak = 0
    while len(pts) < n:
        k = len(pts)
        arr = np.array(pts)
        cand = rng.random((tries, 2))
        bad = _cross_any(arr[-1], cand, arr[:-2], arr[1:-1]) if k >= 2 else np.zeros(tries, bool)
        if k >= n - max(3, n // 6) and k >= 3:  # the closing segment must stay possible
            bad |= _cross_any(arr[0], cand, arr[1:-1], arr[2:])
        good = np.flatnonzero(~bad)
        if len(good):
            pts.append(cand[good[0]])
            streak = 0
            continue
        fails += 1
        streak += 1
        back = min(k - 1, int(rng.integers(1, 2 + 2 ** min(streak, 6))))
        del pts[k - back:]
        if fails > 20 * n:
            pts, fails = [rng.random(2)], 0
    return np.array(pts)
