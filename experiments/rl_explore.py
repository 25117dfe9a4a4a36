"""What the RL exploration finds before any fine-tuning (the README's "Where RL stalls").

    python experiments/rl_explore.py [--episodes 24] [--domains 48] [--workers 2] [--weights sl.npz]

Takes the training domains of ``quadfront train rl`` (seed 1, the usable ones: valid, at most
1500 quads, mean scaled Jacobian >= 0.75, no region split, as the trainer filters them),
meshes each once without noise and ``--episodes`` times with the trainer's exploration noise
(eta 0.99, alpha 0.05, sigma2 1e-4; ``train_rl.episode``), and prints per domain and on
average: the EP fraction of the noise-free mesh, of the episode with the best R_fin (the one
Algorithm 2 keeps), the lowest over the episodes and their mean; the correlation of EP
fraction and R_fin over the episodes; and the share of episodes whose R_fin beats the
noise-free mesh's.

``--fit 20,40,19`` then fine-tunes the networks (``train_rl.fine_tune``) on the rows of those
domains' best-R_fin episodes alone (``--lr``, ``--epochs``, ``--batch``, ``--sl-mix`` SL rows
per row) and prints each domain's noise-free R_fin before, kept and after: can the
fine-tuning copy a kept mesh at all? Nothing is written but a temporary weights file.

``--null 8`` is the control: it fine-tunes the networks ``--rounds`` times on fresh samples of
``--rows`` rows of the SL dataset alone (no episode, no reward: the teacher's rows the
networks were trained on; ``--lr``, ``--epochs``, ``--batch``), eight times with different
seeds, and meshes the held-out domains and the trainer's validation domains with each: what
does a fine-tuning that carries no RL signal do to the meshes?

``--heldout`` runs the same measurement on the 37 held-out domains of ``quadfront bench
quality`` instead (the domains the policies are judged on; their sizes, clean-up on), and
``--explore greedy`` takes the most probable action of the noisy pi_a / pi_b probabilities
instead of sampling it (``train rl --explore greedy``).

``--counterfactual 200`` measures what one decision is worth. Per usable training domain it
meshes the noise-free mesh and 200 counterfactual episodes, each the same front with one
decision changed (the ``counterfactual`` policy this script registers: the learned kernel's
public pieces, with candidate ``index`` at relax level 0 decided otherwise: a candidate pi_a
accepted is rejected, or the reverse, or pi_b's second most probable type goes first) and the
rest decided by the networks as usual. It prints, per kind of change, how often the mesh changed and how often
it came out better (R_fin, EP fraction, and ``rl_rows.local_reward`` within 2 element sizes
of the changed vertex); then whether "better" can be predicted from the state the networks
see: the ROC AUC of a small classifier trained on the other domains' decisions (five folds by
domain; 0.5 is chance). A policy can only learn the part of a decision's worth its state
predicts.

``--shift`` asks whether a global knob beats the SL networks where a per-decision one cannot:
it adds a constant to pi_a's accept logit and to pi_b's four type logits (``shifted``; each
shift ``DA,B1,B2,B3,B4``, ``;``-separated, default the eleven of the README) and meshes the
held-out domains and the trainer's validation domains with each, noise-free. A shift is the
cheapest policy change that acts on every decision alike (the SL export's prior correction is
one), so its effect does not depend on crediting single decisions.
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp

import numpy as np
from numba import njit

from quadfront.learn import rl_rows, train_rl
from quadfront.learn.data import family_of
from quadfront.policy import learned, net, register

COUNTERFACTUAL = "counterfactual"


@njit(cache=True)
def _forced(S, n, PR, buf, relax, W, X, change):
    """The learned kernel's proposals (noise-free) with pi_a's verdict reversed (change 0)
    or pi_b's second most probable type first (change 1)."""
    out = X[3]
    o2 = learned.accept_probabilities(S, n, buf, W, X)
    if change == 0:
        if o2[1] >= 0.5:
            out[7] = 0.0
            return 0
    elif relax == 0 and o2[1] < 0.5:
        out[7] = 0.0
        return 0
    out[7] = 1.0
    probs = learned.type_probabilities(W, X).copy()
    first = -1
    if change == 1:
        b1 = int(np.argmax(probs))
        first = 0 if b1 != 0 else 1
        for i in range(4):
            if i != b1 and probs[i] > probs[first]:
                first = i
    return learned.type_rows(S, n, PR, buf, relax, W, X, probs, first, first >= 0)


@njit(cache=True)
def counterfactual_propose(S, n, PR, buf, relax, W, X):
    """The learned propose kernel, but the relax-0 candidate number ``W[9][0]`` (counted over
    the whole ``mesh`` call in ``W[9][2]``) is decided otherwise (``W[9][1]``: 0 pi_a's verdict
    reversed, 1 pi_b's second most probable type first)."""
    force = W[9]
    change = -1
    if relax == 0:
        if force[2] == force[0]:
            change = int(force[1])
        force[2] += 1.0
    if change < 0:
        cnt = learned.net_propose(S, n, PR, buf, relax, W, X)
    else:
        cnt = _forced(S, n, PR, buf, relax, W, X, change)
    if relax == 0:
        learned.record(S, n, X, 0, X[3][7], PR, -1)
    return cnt


register(COUNTERFACTUAL, counterfactual_propose, learned.commit, bind=learned.binder("sl"),
         doc="experiments/rl_explore.py: the learned kernel with one decision changed")


def force(index: int, change: int) -> tuple:
    """The extra array of a counterfactual episode (``train_rl.episode(extra=...)``): the
    relax-0 candidate number ``index`` decided otherwise (``change`` 0 reverses pi_a's
    verdict, 1 puts pi_b's second most probable type first)."""
    return (np.array([float(index), float(change), 0.0]),)


def counterfactual_episode(job: tuple) -> dict:
    """``train_rl.episode`` of (path, domain, spec, seed, noise, index, change) with the
    counterfactual policy (a module function, so the worker processes register it too)."""
    *ep, index, change = job
    return train_rl.episode(tuple(ep), policy=COUNTERFACTUAL, extra=force(index, change))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=24)
    ap.add_argument("--domains", type=int, default=48)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--weights", default=str(net.default_path("sl")))
    ap.add_argument("--seed", type=int, default=5, help="seed of the episodes' noise")
    ap.add_argument("--fit", default="", help="domains whose best episodes are fitted")
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--sl-mix", type=float, default=0.0)
    ap.add_argument("--heldout", action="store_true", help="the held-out domains instead")
    ap.add_argument("--null", type=int, default=0, help="fine-tunings on SL rows alone")
    ap.add_argument("--rounds", type=int, default=4, help="--null: fine-tunings per run")
    ap.add_argument("--rows", type=int, default=15000, help="--null: SL rows per network")
    ap.add_argument("--explore", choices=("sample", "greedy"), default="sample")
    ap.add_argument("--counterfactual", type=int, default=0,
                    help="episodes per domain with one decision changed")
    ap.add_argument("--shift", nargs="?", const=DEFAULT_SHIFTS, default="",
                    help="logit shifts DA,B1,B2,B3,B4 separated by ';' (no value: the README's)")
    a = ap.parse_args()
    specs = [(family_of(1, i), 1, i) for i in range(a.domains)]
    noise = (train_rl.Args.eta, train_rl.Args.alpha, train_rl.Args.sigma2) \
        + ((1.0,) if a.explore == "greedy" else ())
    rng = np.random.default_rng(a.seed)
    if a.null:
        return null(a)
    if a.shift:
        return shift(a)
    if a.heldout:
        return heldout(a, noise, rng)
    if a.counterfactual:
        return counterfactual(a, specs, rng)
    with cf.ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as ex:
        base = list(ex.map(train_rl.episode, [(a.weights, d, s, 0, None)
                                              for d, s in enumerate(specs)], chunksize=1))
        usable = [r["dom"] for r in base if train_rl.usable(r, train_rl.Args())]
        jobs = [(a.weights, d, specs[d], int(rng.integers(1, 2**62)), noise)
                for d in usable for _ in range(a.episodes)]
        noisy = list(ex.map(train_rl.episode, jobs, chunksize=1))
    rows = []
    best_of = {}
    for d in usable:
        b = base[d]
        eps = [r for r in noisy if r["dom"] == d and r.get("valid")]
        if not eps:
            continue
        ep = np.array([r["ep_frac"] for r in eps])
        rf = np.array([r["r_fin"] for r in eps])
        kept = eps[int(np.argmax(rf))]
        best_of[d] = kept
        corr = float(np.corrcoef(ep, rf)[0, 1]) if ep.std() > 0 and rf.std() > 0 else np.nan
        beat = float((rf > b["r_fin"]).mean())
        rows.append((b["ep_frac"], kept["ep_frac"], ep.min(), ep.mean(), corr, beat))
        print(f"domain {d:3d}: EP noise-free {100 * b['ep_frac']:5.2f} %, best-R_fin episode "
              f"{100 * kept['ep_frac']:5.2f} %, lowest {100 * ep.min():5.2f} %, mean "
              f"{100 * ep.mean():5.2f} %; R_fin {b['r_fin']:.3f} -> best {rf.max():.3f}; "
              f"corr(EP, R_fin) {corr:+.2f}; episodes beating it {100 * beat:.0f} %")
    r = np.array(rows)
    print(f"{len(r)} domains x {a.episodes} episodes: mean EP noise-free {100 * r[:, 0].mean():.2f} %,"
          f" best-R_fin episode {100 * r[:, 1].mean():.2f} %, lowest {100 * r[:, 2].mean():.2f} %,"
          f" mean of the episodes {100 * r[:, 3].mean():.2f} %; mean corr(EP, R_fin) "
          f"{np.nanmean(r[:, 4]):+.2f}; episodes beating the noise-free mesh "
          f"{100 * r[:, 5].mean():.0f} %")
    if a.fit:
        fit([int(d) for d in a.fit.split(",")], best_of, base, specs, a)


def _heldout_episode(job: tuple) -> dict:
    """One held-out case meshed with the weights at ``path`` and noise (None: noise-free)."""
    from quadfront.bench.suites import heldout as cases
    from quadfront.meshing import mesh

    name, path, seed, noise = job
    c = cases(names=[name])[0]
    learned.seed_noise(int(seed))
    try:
        m = mesh(c.domain, c.size, policy="sl", weights=net.load_weights(path).arrays(noise),
                 validate=False)
    except Exception as exc:  # noqa: BLE001 - counted as an invalid episode
        return {"name": name, "seed": seed, "valid": False, "error": str(exc)}
    r = m.report()
    return {"name": name, "seed": seed, "valid": not m.validate(), "ep_frac": r["ep_frac"],
            "sj_mean": r["sj_mean"], "r_fin": r["r_fin"]}


def heldout(a, noise: tuple, rng: np.random.Generator) -> None:
    from quadfront.bench.suites import heldout_names

    names = heldout_names()
    jobs = [(n, a.weights, 0, None) for n in names]
    jobs += [(n, a.weights, int(rng.integers(1, 2**62)), noise) for n in names
             for _ in range(a.episodes)]
    with cf.ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as ex:
        recs = list(ex.map(_heldout_episode, jobs, chunksize=1))
    rows = []
    for n in names:
        b = next(r for r in recs if r["name"] == n and r["seed"] == 0)
        eps = [r for r in recs if r["name"] == n and r["seed"] != 0 and r.get("valid")]
        if not b.get("valid") or not eps:
            print(f"{n}: no valid noise-free mesh or episode")
            continue
        ep = np.array([r["ep_frac"] for r in eps])
        kept = max(eps, key=lambda r: r["r_fin"])
        beat = float(np.mean([r["r_fin"] > b["r_fin"] for r in eps]))
        rows.append((b["ep_frac"], kept["ep_frac"], ep.min(), ep.mean(), beat, b["sj_mean"],
                     kept["sj_mean"]))
        print(f"{n:22s} EP noise-free {100 * b['ep_frac']:5.2f} %, best-R_fin episode "
              f"{100 * kept['ep_frac']:5.2f} %, lowest {100 * ep.min():5.2f} %, mean "
              f"{100 * ep.mean():5.2f} %; episodes beating its R_fin {100 * beat:.0f} %")
    r = np.array(rows)
    print(f"{len(r)} held-out domains x {a.episodes} episodes ({a.explore}): mean EP noise-free "
          f"{100 * r[:, 0].mean():.2f} % (SJ {r[:, 5].mean():.3f}), best-R_fin episode "
          f"{100 * r[:, 1].mean():.2f} % (SJ {r[:, 6].mean():.3f}), lowest "
          f"{100 * r[:, 2].mean():.2f} %, mean of the episodes {100 * r[:, 3].mean():.2f} %; "
          f"domains where an episode has fewer EPs than the noise-free mesh "
          f"{int((r[:, 2] < r[:, 0]).sum())}; episodes beating the noise-free R_fin "
          f"{100 * r[:, 4].mean():.0f} %")


def summary(recs: list[dict]) -> tuple[float, float, float]:
    """Mean EP fraction, scaled Jacobian and R_fin of the valid records (held-out records
    carry no fallback counts, so not ``train_rl.summary``)."""
    ok = [r for r in recs if r.get("valid")]
    return (float(np.mean([r["ep_frac"] for r in ok])), float(np.mean([r["sj_mean"] for r in ok])),
            float(np.mean([r["r_fin"] for r in ok])))


DEFAULT_SHIFTS = ("-1,0,0,0,0;1,0,0,0,0;-0.3,0,0,0,0;0.3,0,0,0,0;0,1,0,0,0;0,0,-1,0,0;"
                  "0,0,1,0,0;0,0,-0.4,0,0;0,0,0,1,1;0,0,0,-1,-1;0,0,0,0.4,0.4")


def shifted(layers: dict, da: float, db) -> dict:
    """A copy of the networks' layers with ``da`` added to pi_a's accept logit (half to the
    accept output, minus half to the reject one) and ``db`` (4,) to pi_b's type logits."""
    out = {k: list(v) for k, v in layers.items()}
    w, b = out["a"][-1]
    out["a"][-1] = (w, b + np.array([-0.5 * da, 0.5 * da]))
    w, b = out["b"][-1]
    out["b"][-1] = (w, b + np.asarray(db, float))
    return out


def _validation_domains(ex, weights: str) -> tuple[list, list[int]]:
    """The trainer's validation specs and the usable ones (its filter on the SL meshes)."""
    vseed = 1 + train_rl.VAL_SALT
    vspecs = [(family_of(vseed, i), vseed, i) for i in range(train_rl.Args.val_domains)]
    vdoms = [r["dom"] for r in ex.map(train_rl.episode, [(weights, d, s, 0, None)
                                                         for d, s in enumerate(vspecs)])
             if train_rl.usable(r, train_rl.Args())]
    return vspecs, vdoms


def shift(a) -> None:
    import tempfile
    from pathlib import Path

    from quadfront.bench.suites import heldout_names
    names = heldout_names()
    shifts = [[float(x) for x in s.split(",")] for s in a.shift.split(";") if s.strip()]
    if any(len(s) != 5 for s in shifts):
        raise SystemExit("--shift takes DA,B1,B2,B3,B4 per shift")
    with tempfile.TemporaryDirectory() as tmp, \
            cf.ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as ex:
        vspecs, vdoms = _validation_domains(ex, a.weights)

        def measure(path: str) -> tuple[tuple, tuple]:
            h = list(ex.map(_heldout_episode, [(n, path, 0, None) for n in names], chunksize=1))
            v = list(ex.map(train_rl.episode, [(path, d, vspecs[d], 0, None) for d in vdoms],
                            chunksize=1))
            return summary(h), summary(v)

        h0, v0 = measure(a.weights)
        print(f"SL: held-out EP {100 * h0[0]:.2f} % SJ {h0[1]:.3f} R_fin {h0[2]:.3f}; validation "
              f"R_fin {v0[2]:.3f}", flush=True)
        res = []
        for i, s in enumerate(shifts):
            out = Path(tmp) / f"shift{i}.npz"
            net.save_weights(out, shifted(net.load_weights(a.weights).layers(), s[0], s[1:]),
                             training={}, metrics={}, policy="rl")
            h, v = measure(str(out))
            res.append((h, v))
            print(f"shift a {s[0]:+g}, b {s[1]:+g} {s[2]:+g} {s[3]:+g} {s[4]:+g}: held-out EP "
                  f"{100 * h[0]:.2f} % SJ {h[1]:.3f} R_fin {h[2]:.3f}; validation R_fin "
                  f"{v[2]:.3f}", flush=True)
    hep = np.array([r[0][0] for r in res])
    vr = np.array([r[1][2] for r in res])
    pick = int(np.argmax(vr))
    better = int(sum(r[0][0] < h0[0] and r[0][1] >= h0[1] for r in res))
    print(f"{len(res)} shifts: held-out EP {100 * hep.min():.2f}-{100 * hep.max():.2f} % against "
          f"SL's {100 * h0[0]:.2f} %; {better} with fewer EPs at SL's mean SJ or better; the one "
          f"with the best validation R_fin ({vr[pick]:.3f} against SL's {v0[2]:.3f}) has held-out "
          f"EP {100 * hep[pick]:.2f} %")


def null(a) -> None:
    import tempfile
    from pathlib import Path

    from quadfront.bench.suites import heldout_names
    sl = train_rl.load_sl_rows("")
    if sl is None:
        raise SystemExit("--null needs the SL dataset in the cache (`quadfront train data`)")
    alphas = train_rl.sl_alphas(sl)
    names = heldout_names()

    def measure(ex, path: str) -> tuple[tuple, tuple]:
        h = list(ex.map(_heldout_episode, [(n, path, 0, None) for n in names], chunksize=1))
        v = list(ex.map(train_rl.episode, [(path, d, vspecs[d], 0, None) for d in vdoms],
                        chunksize=1))
        return summary(h), summary(v)

    res = []
    with tempfile.TemporaryDirectory() as tmp, \
            cf.ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as ex:
        vspecs, vdoms = _validation_domains(ex, a.weights)
        h0, v0 = measure(ex, a.weights)
        print(f"SL: held-out EP {100 * h0[0]:.2f} % SJ {h0[1]:.3f} R_fin {h0[2]:.3f}; validation "
              f"R_fin {v0[2]:.3f}")
        for i in range(a.null):
            layers = net.load_weights(a.weights).layers()
            for rnd in range(1, a.rounds + 1):
                rng = np.random.default_rng([a.seed, i, rnd])
                rows = {}
                for k in net.NET_NAMES:
                    pick = rng.choice(len(sl[f"x_{k}"]), min(a.rows, len(sl[f"x_{k}"])),
                                      replace=False)
                    rows[f"x_{k}"], rows[f"y_{k}"] = sl[f"x_{k}"][pick], sl[f"y_{k}"][pick]
                args = train_rl.Args(lr=a.lr, epochs=a.epochs, batch=a.batch, seed=a.seed + i)
                layers, _ = train_rl.fine_tune(layers, rows, args, rnd, alphas)
            out = Path(tmp) / f"null{i}.npz"
            net.save_weights(out, layers, training={}, metrics={}, policy="rl")
            h, v = measure(ex, str(out))
            res.append((h, v))
            print(f"null {i}: held-out EP {100 * h[0]:.2f} % SJ {h[1]:.3f} R_fin {h[2]:.3f}; "
                  f"validation R_fin {v[2]:.3f}", flush=True)
    hep = np.array([r[0][0] for r in res])
    vr = np.array([r[1][2] for r in res])
    pick = int(np.argmax(vr))
    print(f"{a.null} fine-tunings on SL rows alone ({a.rounds} x {a.rows} rows, lr {a.lr:g}, "
          f"{a.epochs} epochs, batch {a.batch}): held-out EP {100 * hep.mean():.2f} % (range "
          f"{100 * hep.min():.2f}-{100 * hep.max():.2f}) against SL's {100 * h0[0]:.2f} %; the one "
          f"with the best validation R_fin ({vr[pick]:.3f} against SL's {v0[2]:.3f}) has held-out "
          f"EP {100 * hep[pick]:.2f} %")


CHANGES = ("accepted -> rejected", "rejected -> accepted", "second type first")


def counterfactual(a, specs: list, rng: np.random.Generator) -> None:
    targs = train_rl.Args()
    with cf.ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as ex:
        base = list(ex.map(train_rl.episode, [(a.weights, d, s, 0, None, True)
                                              for d, s in enumerate(specs)], chunksize=1))
        base = {r["dom"]: r for r in base if train_rl.usable(r, targs)}
        jobs, meta = [], []
        for d, b in base.items():
            acc = b["rows"]["y_a"]
            for k in rng.choice(len(acc), min(a.counterfactual, len(acc)), replace=False):
                change = int(rng.integers(0, 2)) if acc[k] else 0
                jobs.append((a.weights, d, specs[d], 0, None, int(k), change))
                meta.append((d, int(k), 2 if change else int(not acc[k])))
        res = list(ex.map(counterfactual_episode, jobs, chunksize=8))
    xs, kinds, doms, dv = [], [], [], []
    for (d, k, kind), r in zip(meta, res, strict=True):
        b = base[d]
        if not r.get("valid"):
            continue
        p, h = b["rows"]["p_a"][k:k + 1], 2.0 * b["mesh"]["size"]
        loc = (rl_rows.local_reward(r["mesh"]["points"], r["mesh"]["quads"], p, h)
               - rl_rows.local_reward(b["mesh"]["points"], b["mesh"]["quads"], p, h))[0]
        rp, bp = r["mesh"]["points"], b["mesh"]["points"]
        changed = not (np.array_equal(r["mesh"]["quads"], b["mesh"]["quads"])
                       and rp.shape == bp.shape and np.allclose(rp, bp))
        xs.append(b["rows"]["x_a"][k])
        kinds.append(kind)
        doms.append(d)
        dv.append((changed, r["r_fin"] - b["r_fin"], b["ep_frac"] - r["ep_frac"],
                   np.nan_to_num(loc)))
    x, kinds, doms, dv = np.array(xs), np.array(kinds), np.array(doms), np.array(dv)
    print(f"{len(base)} domains, {len(res)} counterfactual episodes "
          f"({len(res) - len(x)} invalid)")
    for kind, name in enumerate(CHANGES):
        m = kinds == kind
        ch = m & (dv[:, 0] > 0)
        if not ch.any():
            continue
        better = [f"{100 * np.mean(dv[ch, c] > 0):.0f} %" for c in (1, 2, 3)]
        aucs = [_fold_auc(x[ch], dv[ch, c] > 0, doms[ch]) for c in (1, 2, 3)]
        print(f"{name:22s} n {m.sum():5d}, mesh changed {100 * ch.sum() / m.sum():3.0f} %; of the "
              f"changed: better by R_fin {better[0]}, by EP {better[1]}, locally {better[2]} "
              f"(mean R_fin change {dv[ch, 1].mean():+.4f}); predicted from the state: AUC "
              f"{aucs[0]:.3f} / {aucs[1]:.3f} / {aucs[2]:.3f}")


def _auc(score: np.ndarray, y: np.ndarray) -> float:
    r = np.empty(len(score))
    r[np.argsort(score)] = np.arange(len(score))
    pos = y.astype(bool)
    return float((r[pos].mean() - (pos.sum() - 1) / 2) / max((~pos).sum(), 1))


def _fold_auc(x: np.ndarray, y: np.ndarray, groups: np.ndarray, folds: int = 5) -> float:
    """ROC AUC of a small classifier (one hidden layer of 32) over folds by domain."""
    import torch

    if len(x) < 50 or y.all() or not y.any():
        return float("nan")
    torch.manual_seed(0)
    g = np.unique(groups)
    np.random.default_rng(0).shuffle(g)
    score = np.zeros(len(x))
    for part in np.array_split(g, folds):
        te = np.isin(groups, part)
        mu, sd = x[~te].mean(0), x[~te].std(0) + 1e-6
        model = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 32), torch.nn.ReLU(),
                                    torch.nn.Linear(32, 1))
        opt = torch.optim.Adam(model.parameters(), 1e-3, weight_decay=1e-3)
        xt = torch.tensor((x[~te] - mu) / sd, dtype=torch.float32)
        yt = torch.tensor(y[~te], dtype=torch.float32)
        for _ in range(200):
            opt.zero_grad()
            torch.nn.functional.binary_cross_entropy_with_logits(model(xt)[:, 0], yt).backward()
            opt.step()
        with torch.no_grad():
            score[te] = model(torch.tensor((x[te] - mu) / sd, dtype=torch.float32))[:, 0].numpy()
    return _auc(score, y)


def fit(doms: list[int], best_of: dict, base: list[dict], specs: list, a) -> None:
    import tempfile
    from pathlib import Path

    parts: dict[str, list] = {}
    for d in doms:
        if d not in best_of:
            raise SystemExit(f"domain {d} is not a usable training domain")
        for k, v in rl_rows.replay_entry((best_of[d], train_rl.Args.floor)).items():
            parts.setdefault(k, []).append(v)
    rows = {k: np.concatenate(v) for k, v in parts.items()}
    alphas = None
    if a.sl_mix > 0:
        sl = train_rl.load_sl_rows("")
        if sl is not None:
            rows = train_rl.mix_rows(rows, sl, a.sl_mix, np.random.default_rng(0))
            alphas = train_rl.sl_alphas(sl)
    args = train_rl.Args(lr=a.lr, epochs=a.epochs, batch=a.batch)
    layers, counts = train_rl.fine_tune(net.load_weights(a.weights).layers(), rows, args, 1,
                                        alphas)
    print(f"fitted rows per network: {counts}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "fit.npz"
        net.save_weights(out, layers, training={}, metrics={}, policy="rl")
        for d in doms:
            r = train_rl.episode((str(out), d, specs[d], 0, None))
            print(f"domain {d:3d}: noise-free R_fin {base[d]['r_fin']:.3f} -> kept "
                  f"{best_of[d]['r_fin']:.3f} -> after fitting {r['r_fin']:.3f} "
                  f"(EP {100 * base[d]['ep_frac']:.2f} -> {100 * best_of[d]['ep_frac']:.2f} -> "
                  f"{100 * r['ep_frac']:.2f} %)")


if __name__ == "__main__":
    main()
