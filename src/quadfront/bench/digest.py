"""Digest of the meshes quadfront makes: one sha256 per (domain, policy, options) of the
points, quads and region arrays, to prove an engine change leaves every mesh bit-identical.

    from quadfront.bench import digest
    digest.digest(quadfront.mesh("l_shape"))          # 64 hex digits
    res = digest.run(digest.cases("quick"))            # {"example_l_shape/rules": hex, ...}

Case sets (``SETS``): ``quick`` (shipped examples, a held-out and a few unseen domains,
layers), ``full`` (quick + the held-out suite + the five paper domains + random polygons no
suite uses). ``experiments/mesh_digest.py`` is the command line over this module and
``tests/test_regression.py`` checks a fixed subset against digests stored in the repository.
"""
from __future__ import annotations

import hashlib
from typing import Any, Callable, Iterable

import numpy as np

POLICIES = ("rules", "sl", "rl", "net")
SETS = ("quick", "full")
QUICK_HELDOUT = ("circle", "random_n32", "glyph_B", "disc_3_sectors")


def digest(m: Any) -> str:
    """sha256 (hex) of a mesh's points (float64), quads and region (int64), in that order."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(m.points, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(m.quads, dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(m.region, dtype=np.int64).tobytes())
    return h.hexdigest()


def unseen(k: int) -> list[tuple[str, Any, float, dict]]:
    """k random polygons (seeds no suite uses), an annulus and a star: (name, domain, size, {})."""
    import quadfront
    from quadfront.bench import suites

    out = []
    for s in range(k):
        rng = np.random.default_rng(900_000 + s)
        ring = suites.random_polygon(rng, int(rng.integers(12, 60)))
        dom = quadfront.load(ring)
        out.append((f"unseen_poly{s}", dom, float(np.sqrt(dom.area / 300.0)), {}))
    out.append(("unseen_annulus", suites.annulus(0.3, 1.0), 0.08, {}))
    out.append(("unseen_star", suites.star(7, 1.0, 0.45), 0.07, {}))
    return out


def cases(which: str) -> list[tuple[str, Any, float | None, dict]]:
    """The cases of set ``which`` ("quick" or "full"): (name, domain, size, mesh options)."""
    import quadfront
    from quadfront.bench import paper, suites

    if which not in SETS:
        raise ValueError(f"unknown digest set {which!r} (one of {', '.join(SETS)})")
    ex = [(f"example_{n}", quadfront.examples.path(n), None, {}) for n in quadfront.examples.names()]
    held = suites.heldout()
    quick_held = [c for c in held if c.name in QUICK_HELDOUT] or held[:3]
    qc = [(f"heldout_{c.name}", c.domain, c.size, {}) for c in quick_held]
    layers = [("layers_square_hole", quadfront.examples.path("square_hole"), None,
               {"boundary_layers": 2})]
    quick = ex + qc + unseen(3) + layers
    if which == "quick":
        return quick
    full = quick + [(f"heldout_{c.name}", c.domain, c.size, {}) for c in held if c not in quick_held]
    full += [(f"paper_{c.name}", c.domain, c.size, {}) for c in paper.paper_cases()]
    full += unseen(12)[3:]
    return full


def run(case_list: Iterable[tuple[str, Any, float | None, dict]],
        policies: Iterable[str] = POLICIES,
        progress: Callable[[str, str, Any, float], None] | None = None) -> dict[str, str]:
    """Mesh every case with every policy: {"name/policy": digest}. ``progress(key, hex, mesh,
    seconds)`` is called after each mesh."""
    import time

    import quadfront

    policies = tuple(policies)
    res: dict[str, str] = {}
    for name, dom, size, kw in case_list:
        for pol in policies:
            t0 = time.perf_counter()
            m = quadfront.mesh(dom, size, policy=pol, **kw)
            key = f"{name}/{pol}"
            res[key] = digest(m)
            if progress is not None:
                progress(key, res[key], m, time.perf_counter() - t0)
    return res


def total(res: dict[str, str]) -> str:
    """One sha256 over every digest, in key order (the hash a commit message can cite)."""
    return hashlib.sha256("".join(res[k] for k in sorted(res)).encode()).hexdigest()


def compare(res: dict[str, str], ref: dict[str, str]) -> tuple[list[str], list[str]]:
    """(keys whose digest differs from ``ref``, keys ``ref`` does not have)."""
    bad = [k for k in res if k in ref and ref[k] != res[k]]
    missing = [k for k in res if k not in ref]
    return bad, missing
