"""Search at inference on the held-out set: `net` alone against `net --search K` (docs/learning.md).

    python experiments/search_heldout.py --k 4

Per domain: EP fraction, mean scaled Jacobian, R_fin and time of the network's own mesh
(search 1) and of the best of K episodes (``mesh(search=K)``), their paired differences with a
95 % bootstrap interval over domains, and the cost (time ratio). Both meshes validated.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import quadfront as qf
from quadfront.bench.suites import heldout


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=int, default=4)
    ap.add_argument("--limit", type=int, default=0)
    ap.add_argument("--cleanup", default=True, help="greedy, learned or none (default: mesh's)")
    args = ap.parse_args(argv)
    cases = heldout()
    if args.limit:
        cases = cases[:args.limit]
    rows = []
    for c in cases:
        out = []
        for k in (1, args.k):
            t0 = time.perf_counter()
            m = qf.mesh(c.domain, c.size, policy="net", search=k, cleanup=args.cleanup)
            dt = time.perf_counter() - t0
            q = m.quality()
            assert not m.validate(), c.name
            out.append((q["ep_frac"], q["sj_mean"], q["r_fin"], dt))
        rows.append(out)
        print(f"{c.name:24s} EP {out[0][0]:.3%} -> {out[1][0]:.3%}  R_fin {out[0][2]:.4f} -> "
              f"{out[1][2]:.4f}  {out[0][3]:.2f} s -> {out[1][3]:.2f} s", flush=True)
    a = np.array(rows)   # (domains, 2, 4)
    rng = np.random.default_rng(0)
    for j, (name, scale) in enumerate((("EP", 100.0), ("mean SJ", 1.0), ("R_fin", 1.0))):
        d = (a[:, 1, j] - a[:, 0, j]) * scale
        boots = [d[rng.integers(0, len(d), len(d))].mean() for _ in range(4000)]
        print(f"{name:8s} search 1 {a[:, 0, j].mean() * scale:.4f}  search {args.k} "
              f"{a[:, 1, j].mean() * scale:.4f}  difference {d.mean():+.4f} "
              f"[{np.percentile(boots, 2.5):+.4f}, {np.percentile(boots, 97.5):+.4f}]")
    print(f"time: {a[:, 0, 3].sum():.1f} s -> {a[:, 1, 3].sum():.1f} s "
          f"({a[:, 1, 3].sum() / a[:, 0, 3].sum():.2f}x); {len(rows)} domains, all valid")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
