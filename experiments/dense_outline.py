"""A densely traced outline (docs/method.md, "The front's spatial grid"): python experiments/dense_outline.py

A 3 x 1 ellipse traced by 2,000 vertices with a wavy radius and a little noise (seed 99), as a
digitised or GIS outline comes: the noise makes hundreds of input vertices turn the boundary by
more than 30 degrees, so they are kept as seeds a few thousandths apart, while the interior
grades up to the default size (0.3). Meshes it with each policy at the default size and prints
quads, time, the scaled Jacobian and the engine's step-bound count; ``--write F.geojson`` also
writes the domain.
"""
from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

import quadfront


def ring(n: int = 2000, seed: int = 99) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    r = 1 + 0.05 * np.sin(7 * t) + 0.002 * rng.standard_normal(n)
    return np.c_[3 * r * np.cos(t), r * np.sin(t)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policies", default="rules,sl,rl")
    ap.add_argument("--write", default="", help="also write the domain as GeoJSON")
    a = ap.parse_args()
    xy = ring()
    if a.write:
        coords = [[float(x), float(y)] for x, y in np.vstack([xy, xy[:1]])]
        with open(a.write, "w", encoding="utf-8") as f:
            json.dump({"type": "Polygon", "coordinates": [coords]}, f)
    dom = quadfront.Domain.from_rings(xy)
    for policy in a.policies.split(","):
        t0 = time.perf_counter()
        m = quadfront.mesh(dom, policy=policy)
        q = m.quality()
        print(f"{policy}: {len(m.quads)} quads in {time.perf_counter() - t0:.1f} s, "
              f"{len(m.seeds.points)} seeds; scaled Jacobian worst {q['sj_worst']:.3f} mean "
              f"{q['sj_mean']:.3f}; EP {100 * q['ep_frac']:.1f} %; step_bound "
              f"{m.info['fallbacks'].get('step_bound', 0)}; valid {m.validate() == []}",
              flush=True)


if __name__ == "__main__":
    main()
