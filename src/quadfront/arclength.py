"""Numerics along the rings of a boundary, on flat arrays of ring vertices (``start`` and
``count`` delimit each ring): thinning by the local size, the integral of 1/s along segments,
and the cyclic envelope min_j s_j + g d(i, j) that bounds the gradation (``seeding``)."""
from __future__ import annotations

import numpy as np

__all__ = ["cyclic_envelope", "integral_inverse_size", "thin"]


def thin(seglen: np.ndarray, s: np.ndarray, start: np.ndarray, count: np.ndarray
         ) -> np.ndarray:
    """Ring vertices about half their size apart along each ring (every ring's first vertex
    and every vertex after a gap of at least s / 2 since the last kept one)."""
    keep = np.zeros(len(s), dtype=bool)
    for a, n in zip(start.tolist(), count.tolist()):
        acc = np.inf
        for i in range(a, a + n):
            if acc >= 0.5 * s[i]:
                keep[i] = True
                acc = 0.0
            acc += seglen[i]
    return keep


def integral_inverse_size(length: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> np.ndarray:
    """Integral of 1/s over segments where s runs linearly from s0 to s1: length / logmean."""
    ratio = s1 / s0
    with np.errstate(divide="ignore", invalid="ignore"):
        logmean = np.where(np.abs(ratio - 1) > 1e-9, (s1 - s0) / np.log(ratio), 0.5 * (s0 + s1))
    return length / logmean


def cyclic_envelope(s: np.ndarray, t: np.ndarray, ring_len: np.ndarray, ring_of: np.ndarray,
                     start: np.ndarray, count: np.ndarray, g: float) -> tuple[np.ndarray, float]:
    """min_j s_j + g * d(i, j) over each ring, d the cyclic arc-length distance; and a bound
    on its rounding error.

    Each ring is tripled (t - L, t, t + L) so the two running minima of s - g t and s + g t see
    both ways round; a per-ring offset larger than any in-ring range keeps the running minima
    from leaking from one ring into the next.
    """
    m, nr = len(s), len(count)
    local = np.arange(m) - start[ring_of]
    pos = 3 * start[ring_of] + local + np.arange(3)[:, None] * count[ring_of]
    t3 = np.empty(3 * m)
    s3 = np.empty(3 * m)
    r3 = np.empty(3 * m)
    for k in range(3):
        t3[pos[k]] = t + (k - 1) * ring_len[ring_of]
        s3[pos[k]] = s
        r3[pos[k]] = ring_of
    big = 2 * (s.max() + 3 * g * ring_len.max())
    fwd = np.minimum.accumulate(s3 - g * t3 + big * (nr - r3)) - big * (nr - r3) + g * t3
    bwd = np.minimum.accumulate((s3 + g * t3 + big * r3)[::-1])[::-1] - big * r3 - g * t3
    noise = 64 * np.finfo(float).eps * (big * (nr + 1) + 2 * g * ring_len.max())
    # The exact envelope lies between min(s) and s; clipping keeps rounding from leaving it.
    return np.clip(np.minimum(fwd, bwd)[pos[1]], s.min(), s), float(noise)
