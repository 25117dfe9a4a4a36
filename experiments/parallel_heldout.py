"""Every held-out domain cut into two parts and stitched, against its single-process mesh.

    python experiments/parallel_heldout.py [--quads 8000] [--only NAMES]

Each held-out domain (``quadfront.bench.suites.heldout``) at the size that gives about
``--quads`` quads (sqrt(area / quads)) is meshed by ``quadfront.mesh`` and by
``quadfront.parallel.mesh(workers=1, parts=2)``: the same cutting, parts and stitching as on
workers, the parts one after the other in this process. Printed per domain: whether it was
cut, both meshes' quads and mean scaled Jacobian, the seams (interior cut vertices, the
extraordinary ones, the quads touching a cut: worst and mean scaled Jacobian); then the
summary of docs/benchmarks.md ("One domain on two workers").
"""
from __future__ import annotations

import argparse
import math

import numpy as np
import shapely

import quadfront
from quadfront import parallel
from quadfront.bench.suites import heldout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quads", type=float, default=8000.0)
    ap.add_argument("--only", help="comma-separated held-out names")
    a = ap.parse_args()
    names = a.only.split(",") if a.only else None
    rows = []
    print(f"{'domain':20s} {'cut':>3s} {'quads 1':>7s} {'quads 2':>7s} {'SJ 1':>6s} {'SJ 2':>6s} "
          f"{'seam v':>6s} {'EPs':>4s} {'seam SJ worst / mean':>20s} valid")
    for case in heldout(seed=12345, names=names):
        area = shapely.union_all([r.to_shapely() for r in case.domain.regions]).area
        size = math.sqrt(area / a.quads)
        one = quadfront.mesh(case.domain, size=size)
        two = parallel.mesh(case.domain, size, workers=1, parts=2)
        par = two.info["parallel"]
        cut = par["parts"] == 2
        row = dict(name=case.name, cut=cut, q1=len(one.quads), q2=len(two.quads),
                   sj1=one.quality()["sj_mean"], sj2=two.quality()["sj_mean"],
                   valid=two.validate() == [], inner=par["seam_interior"], eps=par["seam_eps"],
                   worst=par["seam_sj_worst"], mean=par["seam_sj_mean"])
        rows.append(row)
        seam = (f"{row['worst']:.2f} / {row['mean']:.2f}" if cut and row["worst"] is not None
                else "-")
        print(f"{row['name']:20s} {'yes' if cut else 'no':>3s} {row['q1']:7d} {row['q2']:7d} "
              f"{row['sj1']:6.3f} {row['sj2']:6.3f} {row['inner']:6d} {row['eps']:4d} "
              f"{seam:>20s} {row['valid']}", flush=True)
    cut = [r for r in rows if r["cut"]]
    dsj = np.array([r["sj2"] - r["sj1"] for r in cut])
    dq = np.array([r["q2"] / r["q1"] - 1.0 for r in cut])
    print(f"valid {sum(r['valid'] for r in rows)}/{len(rows)}; cut {len(cut)} "
          f"(whole: {', '.join(r['name'] for r in rows if not r['cut']) or 'none'})")
    if cut:
        worst = min(cut, key=lambda r: r["worst"] if r["worst"] is not None else 1.0)
        print(f"mean SJ two parts - one: mean {dsj.mean():+.4f}, median {np.median(dsj):+.4f}, "
              f"range {dsj.min():+.3f} ... {dsj.max():+.3f}, within 0.01 on "
              f"{int((np.abs(dsj) <= 0.01).sum())} of {len(cut)}")
        print(f"quads two parts / one - 1: median {np.median(dq):+.1%}, mean {dq.mean():+.1%}, "
              f"max {dq.max():+.1%}")
        print(f"seams: {sum(r['eps'] for r in cut)} of {sum(r['inner'] for r in cut)} interior "
              f"cut vertices extraordinary; quads touching a cut: mean SJ "
              f"{np.mean([r['mean'] for r in cut if r['mean'] is not None]):.3f} (mean over "
              f"domains), worst {worst['worst']:.2f} ({worst['name']})")


if __name__ == "__main__":
    main()
