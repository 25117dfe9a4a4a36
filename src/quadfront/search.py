"""Search at inference (``mesh(search=K)``, ``--search K``): the best of K episodes by R_fin.

Episode 0 is the ranking network's own mesh; episodes 1..K-1 take each close call (the two
best candidates' logits within ``margin``, ``policy.ranker._explore``) either way by a coin
seeded with the episode number, so they differ only where the network hesitates. Every
episode is a whole mesh made and validated as ``mesh`` makes it; the one with the highest
``R_fin`` (paper eq. 13) is returned, with ``info["search"]``: the episodes' ``R_fin`` and EP
fractions, the one chosen and the time of all of them (K meshes' worth).
"""
from __future__ import annotations

import dataclasses
import time
from typing import Any

from .errors import OptionError

SEARCH_MARGIN = 1.0
"""Logit margin of a close call."""


def best_of(mesh, domain: Any, size: Any, k: int, policy: str, weights: Any, kwargs: dict,
            margin: float = SEARCH_MARGIN):
    """The best of ``k`` episodes of the ranking policy ``policy`` ("net") on the domain, each
    made by ``mesh`` (``quadfront.mesh``)."""
    from .policy.ranker import Ranker, _ranker, seed_search

    if policy != "net":
        raise OptionError(f"search needs the ranking policy: --policy net (not {policy})")
    if k < 1:
        raise OptionError(f"search K must be at least 1 (got {k})")
    base = weights if isinstance(weights, Ranker) else _ranker(weights)
    t0 = time.perf_counter()
    best, best_score, chosen, episodes = None, float("-inf"), 0, []
    for j in range(k):
        seed_search(j)
        rk = base if j == 0 else dataclasses.replace(base, margin=margin)
        m = mesh(domain, size, policy=policy, weights=rk, **kwargs)
        q = m.quality()
        score = q["r_fin"] if q["r_fin"] is not None else float("-inf")
        episodes.append({"r_fin": q["r_fin"], "ep_frac": q["ep_frac"]})
        if score > best_score:
            best, best_score, chosen = m, score, j
    best.info["search"] = {"episodes": episodes, "chosen": chosen, "margin": margin,
                           "time_s": time.perf_counter() - t0}
    return best
