"""Digest of the meshes quadfront makes: one sha256 per (domain, policy, options) of the
points and quads arrays, to prove an engine change leaves every mesh bit-identical.

    python experiments/mesh_digest.py --set quick --out before.json
    python experiments/mesh_digest.py --set full --compare before.json

Sets: ``quick`` (shipped examples, a few held-out and unseen domains, layers), ``full`` (quick +
the 37 held-out cases + the five paper domains + random polygons no suite uses). Public API only.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time

import numpy as np

import quadfront
from quadfront.bench import paper, suites

POLICIES = ("rules", "sl", "rl")


def digest(m) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(m.points, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(m.quads, dtype=np.int64).tobytes())
    h.update(np.ascontiguousarray(m.region, dtype=np.int64).tobytes())
    return h.hexdigest()


def unseen(k: int):
    """Random polygons and annuli with seeds no suite uses."""
    out = []
    for s in range(k):
        rng = np.random.default_rng(900_000 + s)
        ring = suites.random_polygon(rng, int(rng.integers(12, 60)))
        dom = quadfront.load(ring)
        out.append((f"unseen_poly{s}", dom, float(np.sqrt(dom.area / 300.0)), {}))
    out.append(("unseen_annulus", suites.annulus(0.3, 1.0), 0.08, {}))
    out.append(("unseen_star", suites.star(7, 1.0, 0.45), 0.07, {}))
    return out


def cases(which: str):
    ex = [(f"example_{n}", quadfront.examples.path(n), None, {}) for n in quadfront.examples.names()]
    held = suites.heldout()
    quick_held = [c for c in held if c.name in ("circle", "random_n32", "glyph_B", "disc_3_sectors")] or held[:3]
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", default="quick", choices=("quick", "full"))
    ap.add_argument("--out")
    ap.add_argument("--compare")
    ap.add_argument("--policies", default=",".join(POLICIES))
    a = ap.parse_args(argv)
    res = {}
    for name, dom, size, kw in cases(a.set):
        for pol in a.policies.split(","):
            t0 = time.perf_counter()
            m = quadfront.mesh(dom, size, policy=pol, **kw)
            key = f"{name}/{pol}"
            res[key] = digest(m)
            print(f"{key:40s} {res[key][:12]} {len(m.quads):7d} quads {time.perf_counter()-t0:6.2f} s",
                  flush=True)
    total = hashlib.sha256("".join(res[k] for k in sorted(res)).encode()).hexdigest()
    print("total", total)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(res, f, indent=1, sort_keys=True)
    if a.compare:
        with open(a.compare) as f:
            ref = json.load(f)
        bad = [k for k in res if k in ref and ref[k] != res[k]]
        missing = [k for k in res if k not in ref]
        print(f"compared {len(res)}: {len(bad)} differ, {len(missing)} not in reference")
        for k in bad:
            print("  DIFFERS", k)
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
