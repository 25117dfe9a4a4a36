"""Paired comparison of `quadfront bench quality --json` runs, per domain, over training seeds.

    quadfront bench quality --json rules.json
    quadfront bench quality --policy net --weights net-s1.npz --json net-s1.json   # one per seed
    python experiments/paired.py rules.json net-s1.json net-s2.json net-s3.json

The first file is the baseline; the others are variants of one method trained with different
seeds. With ``--paired-seeds`` the files are baseline / variant pairs, one per seed
(``paired.py --paired-seeds sl-s1.json rl-s1.json sl-s2.json rl-s2.json ...``: RL against its
own SL start). Per metric (EP fraction, mean / worst scaled Jacobian, R_fin, mesh time) it prints the
baseline mean, each seed's mean and its paired difference (variant - baseline, per domain)
with a 95 % bootstrap interval over domains, and the seeds pooled: the per-domain mean over
seeds minus the baseline, with an interval that resamples domains and seeds. Also: domains
valid, domains without input corners under 20 degrees whose worst SJ is under 0.3, and the
guard's overrides (``next_proposal``) and rule-made steps (``rules_fallback``) per step.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

METRICS = (("ep_frac", "EP fraction", 100.0, "%"), ("cep_frac", "close pairs", 100.0, "%"),
           ("boundary_irregular_frac", "bnd irregular", 100.0, "%"),
           ("sj_mean", "mean SJ", 1.0, ""), ("sj_worst", "worst SJ", 1.0, ""),
           ("r_fin", "R_fin", 1.0, ""), ("interior_size", "interior size", 1.0, ""),
           ("quads", "quads", 1.0, ""), ("time_s", "time", 1.0, " s"))


def load(path: str) -> dict[str, dict]:
    cases = json.loads(Path(path).read_text())["cases"]
    return {c["name"]: c for c in cases}


def boot(d: np.ndarray, rng: np.random.Generator, n: int = 4000) -> tuple[float, float]:
    """95 % interval of the mean of d (domains, seeds): domains and seeds resampled."""
    d = np.atleast_2d(d.T).T if d.ndim == 1 else d
    nd, ns = d.shape
    means = np.empty(n)
    for b in range(n):
        i = rng.integers(0, nd, nd)
        j = rng.integers(0, ns, ns)
        means[b] = d[np.ix_(i, j)].mean()
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("baseline")
    ap.add_argument("variants", nargs="+")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--paired-seeds", action="store_true",
                    help="the files are (baseline, variant) pairs, one pair per seed")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    files = [args.baseline, *args.variants]
    if args.paired_seeds:
        if len(files) % 2:
            ap.error("--paired-seeds takes baseline / variant pairs")
        bases = [load(p) for p in files[0::2]]
        vs = [load(p) for p in files[1::2]]
    else:
        vs = [load(p) for p in args.variants]
        bases = [load(args.baseline)] * len(vs)
    base = bases[0]
    names = [k for k in base if all(b.get(k, {}).get("valid") and v.get(k, {}).get("valid")
                                    for b, v in zip(bases, vs))]
    print(f"{len(names)} domains valid in every run (of {len(base)}); "
          f"valid per variant: {[sum(bool(c.get('valid')) for c in v.values()) for v in vs]}")
    for key, label, scale, unit in METRICS:
        has = [k for k in names if all(r[k].get(key) is not None for r in bases + vs)]
        if not has:
            continue
        b = np.array([[bb[k][key] for bb in bases] for k in has], float).mean(1) * scale
        d = np.array([[v[k][key] * scale - bb[k][key] * scale for bb, v in zip(bases, vs)]
                      for k in has])
        line = f"{label:12s} base {b.mean():.4f}{unit}"
        for s in range(len(vs)):
            lo, hi = boot(d[:, s], rng)
            line += f" | seed {s + 1}: {b.mean() + d[:, s].mean():.4f} ({d[:, s].mean():+.4f} [{lo:+.4f}, {hi:+.4f}])"
        lo, hi = boot(d, rng)
        rel = d.mean() / b.mean() if b.mean() else float("nan")
        line += f" | pooled {d.mean():+.4f} [{lo:+.4f}, {hi:+.4f}] ({rel:+.1%})"
        print(line)
    smooth = [k for k in names if (base[k].get("min_angle") or 0) >= 20.0]
    for i, v in enumerate(vs):
        bad = [k for k in smooth if v[k]["sj_worst"] < 0.3]
        steps = sum(v[k].get("steps", 0) for k in names) or 1
        nxt = sum(v[k]["fallbacks"].get("next_proposal", 0) for k in names)
        rul = sum(v[k]["fallbacks"].get("rules_fallback", 0) for k in names)
        print(f"variant {i + 1}: worst SJ < 0.3 on {len(bad)} of {len(smooth)} domains without "
              f"corners under 20 deg {bad[:4]}; guard overrides {nxt / steps:.2%} of steps, "
              f"rule-made {rul / steps:.2%}")
    steps = sum(base[k].get("steps", 0) for k in names) or 1
    nxt = sum(base[k]["fallbacks"].get("next_proposal", 0) for k in names)
    print(f"baseline: guard overrides {nxt / steps:.2%} of steps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
