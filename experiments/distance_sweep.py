"""A distance field on every held-out domain: element sizes near and far from a point target.

The target is the domain's representative point (shapely: inside it); the field asks
h_min = h / RATIO within 2 h_min of it and the held-out size h from 4 h on. Element size is
sqrt(quad area); "near" quads have their centroid within dist_min of the target, "far" ones
beyond dist_max. Columns: near = mean near size / h_min; far = mean far size / h_max; far/uni
= mean far size over that of the far quads of the same domain meshed at the plain size h_max
(no field): whether the field gives back, away from its target, the elements the mesher makes
for h_max alone. They differ where h_max alone does not give elements of h_max: fronts that
converge (a disc's rows come out at about 0.75 h), curvature, kept vertices of a traced
outline, slivers of a random polygon; far/uni takes those out, far does not.

    python experiments/distance_sweep.py              # the table of docs/benchmarks.md
    python experiments/distance_sweep.py --ratio 10 --only circle,gear_28
    python experiments/distance_sweep.py --hold-size
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import shapely

import quadfront
from quadfront import sizing
from quadfront.bench.suites import heldout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ratio", type=float, default=5.0, help="h / h_min (default 5)")
    ap.add_argument("--only", help="comma-separated held-out names")
    ap.add_argument("--hold-size", action="store_true", help="mesh with --hold-size")
    args = ap.parse_args()
    names = args.only.split(",") if args.only else None
    rows = []
    print(f"{'domain':20s} {'quads':>6s} {'valid':>5s} {'SJ':>6s} {'EP %':>5s} {'near':>5s} "
          f"{'(n)':>4s} {'far':>5s} {'far/uni':>7s} {'time':>5s}")
    for case in heldout(seed=12345, names=names):
        poly = shapely.union_all([r.to_shapely() for r in case.domain.regions])
        p = poly.representative_point()
        h = case.size
        spec = {"type": "distance", "points": [[p.x, p.y]], "h_min": h / args.ratio,
                "h_max": h, "dist_min": 2 * h / args.ratio, "dist_max": 4 * h}
        t = time.perf_counter()
        m = quadfront.mesh(case.domain, size=spec, hold_size=args.hold_size)
        wall = time.perf_counter() - t
        f = sizing.field(spec)
        s, c = _sizes(m)
        d = f.distance(c[:, 0], c[:, 1])
        near, far = d <= f.dist_min, d >= f.dist_max
        rep = m.quality()
        s0, c0 = _sizes(quadfront.mesh(case.domain, size=h, hold_size=args.hold_size))
        far0 = f.distance(c0[:, 0], c0[:, 1]) >= f.dist_max
        row = (case.name, len(m.quads), m.validate() == [], rep["sj_mean"], 100 * rep["ep_frac"],
               s[near].mean() / f.h_min if near.any() else np.nan, int(near.sum()),
               s[far].mean() / f.h_max, s[far].mean() / s0[far0].mean(), wall)
        rows.append(row)
        print(f"{row[0]:20s} {row[1]:6d} {str(row[2]):>5s} {row[3]:6.3f} {row[4]:5.1f} "
              f"{row[5]:5.2f} {row[6]:4d} {row[7]:5.2f} {row[8]:7.2f} {row[9]:5.1f}", flush=True)
    near = np.array([r[5] for r in rows])
    far = np.array([r[7] for r in rows])
    rel = np.array([r[8] for r in rows])
    sj = np.array([r[3] for r in rows])

    def within(v):
        return int(np.sum(np.abs(v - 1) <= 0.2))

    print(f"valid {sum(r[2] for r in rows)}/{len(rows)}; mean SJ {sj.mean():.3f}"
          f" (>= 0.9 on {int((sj >= 0.9).sum())}); within 20 %: near/h_min on {within(near)}"
          f" (median {np.nanmedian(near):.2f}), far/h_max on {within(far)} (median "
          f"{np.median(far):.2f}), far/uniform on {within(rel)} (median {np.median(rel):.2f})")


def _sizes(m) -> tuple[np.ndarray, np.ndarray]:
    """sqrt(area) and centroid of every quad."""
    q = m.points[m.quads]
    x, y = q[..., 0], q[..., 1]
    return (np.sqrt(0.5 * np.abs((x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y).sum(1))),
            q.mean(axis=1))


if __name__ == "__main__":
    main()
