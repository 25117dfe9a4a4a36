"""The clean-ups compared on the same front meshes, at the clean-up step (docs/learning.md).

    python experiments/cleanup_search.py                 # the 24 validation domains of train cleanup
    python experiments/cleanup_search.py --heldout       # the 37 held-out domains
    python experiments/cleanup_search.py --plate         # the 100k-quad plate: times, best of 3
    python experiments/cleanup_search.py --heldout --slack   # and chains through higher energies
    python experiments/cleanup_search.py --heldout --only greedy,learned --scorers A.npz,B.npz

Front meshes are the meshes ``mesh()`` hands to its clean-up (``learn.cleanup_data``). Each
row: greedy, the learned pass (shipped scorer, default search), the same narrow search in
valence-gain order (no scorer), the teacher's wide search (no beam, every chain); means of EP,
close pairs, boundary irregularity and worst / mean scaled Jacobian right after the clean-up,
and the clean-up's time.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from quadfront.improve import learned_cleanup as lc
from quadfront.improve.cleanup import reduce_eps
from quadfront.learn import train_cleanup
from quadfront.learn.cleanup_data import capture
from quadfront.quality import report


def variants(wide_budget: int, scorers: tuple[str, ...] = ()):
    out = {f"learned, {Path(w).name}": _with(w) for w in scorers}
    return out | {
        "greedy": lambda m: reduce_eps(m.points, m.quads, m.region, m.fixed()),
        "learned": lambda m: lc.reduce_eps_learned(m.points, m.quads, m.region, m.fixed(),
                                                   scorer=lc.shipped_scorer()),
        "narrow, no scorer": lambda m: lc.reduce_eps_learned(m.points, m.quads, m.region,
                                                             m.fixed(), scorer=None),
        "wide, no scorer": lambda m: lc.reduce_eps_learned(
            m.points, m.quads, m.region, m.fixed(), scorer=None, beam=None,
            budget=wide_budget, found=1000, threshold=-np.inf),
        "wide, slack 2, depth 5": lambda m: lc.reduce_eps_learned(
            m.points, m.quads, m.region, m.fixed(), scorer=None, beam=None, depth=5,
            budget=wide_budget, found=1000, threshold=-np.inf, slack=2.0),
    }


def _with(weights: str):
    from quadfront.policy import cleanup_net

    scorer = cleanup_net.load_scorer(weights, lc.FEATURE_SCHEMA, len(lc.FEATURES))
    return lambda m: lc.reduce_eps_learned(m.points, m.quads, m.region, m.fixed(), scorer=scorer)


def run(fronts, names, wide_budget: int, repeat: int = 1, scorers: tuple[str, ...] = ()) -> None:
    for name, fn in variants(wide_budget, scorers).items():
        if name not in names:
            continue
        rows, best = [], None
        for _ in range(repeat):
            total, rows = 0.0, []
            for f in fronts:
                m = f.pipeline_mesh()
                t0 = time.perf_counter()
                m.points, m.quads, m.region, _ = fn(m)
                total += time.perf_counter() - t0
                m.compact()
                r = report(m.points, m.quads)
                rows.append([r["ep_frac"], r["cep_frac"], r["boundary_irregular_frac"],
                             r["sj_worst"], r["sj_mean"]])
            best = total if best is None else min(best, total)
        a = np.mean(rows, axis=0)
        print(f"{name:18s} EP {a[0]:.3%}  close pairs {a[1]:.3%}  boundary irregular "
              f"{a[2]:.3%}  SJ worst {a[3]:.3f} mean {a[4]:.4f}  {best:.2f} s", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--heldout", action="store_true")
    ap.add_argument("--plate", action="store_true")
    ap.add_argument("--slack", action="store_true",
                    help="also the wide search through chains that raise the energy by up to 2 "
                         "(a temporary EP) on the way, depth 5 (slow: about 10 minutes held out)")
    ap.add_argument("--seed", type=int, default=1, help="seed of train cleanup's domains")
    ap.add_argument("--scorers", default="",
                    help="comma-separated scorer .npz files (train cleanup --out) run as "
                         "'learned' with each")
    ap.add_argument("--only", default="", help="comma-separated variants to run")
    args = ap.parse_args()
    scorers = tuple(w for w in args.scorers.split(",") if w)
    names = set(variants(0, scorers)) - {"wide, slack 2, depth 5"}
    if args.only:
        names &= set(args.only.split(",")) | {f"learned, {Path(w).name}" for w in scorers}
    if args.slack:
        names.add("wide, slack 2, depth 5")
    if args.plate:
        from quadfront.bench.suites import speed_domain

        dom, size = speed_domain(100_000)
        fronts = [capture(dom, size, "plate")]
        run(fronts, {"greedy", "learned"}, 0, repeat=3)
        return
    if args.heldout:
        from quadfront.bench.suites import heldout

        fronts = [capture(c.domain, c.size, c.name) for c in heldout()]
        run(fronts, names, 1500, scorers=scorers)
        return
    quads = (float(train_cleanup.Args.min_quads), float(train_cleanup.Args.max_quads))
    fronts = [f for f in (train_cleanup._front_task((args.seed + train_cleanup.VAL_SALT, i,
                                                     quads)) for i in range(24)) if f]
    run(fronts, names, 400, scorers=scorers)


if __name__ == "__main__":
    main()
