"""Reinforcement fine-tuning of the policy networks (paper §3.3, Algorithm 2, eqs. 9-13).

    quadfront train rl [--rounds 20] [--domains 48] [--episodes 8] [--top-k 4] [--workers 2] ...

Starting from the SL networks (the shipped ``sl.npz`` or ``--sl``), every round

1. meshes each training domain ``--episodes`` times with exploration noise:
   pi_a / pi_b probabilities eta p + (1 - eta) Dir(alpha) with the action sampled
   from them (``--explore greedy``: the most probable one), N(0, sigma2 I) on
   pi_c / pi_d's outputs (paper eqs. 9-10; eta 0.99, alpha 0.05, sigma2 1e-4);
2. scores each mesh by R_fin = mean(R^s R^ep) + min(R^s R^ep) (eqs. 11-13,
   ``quality.r_fin``) and keeps, per domain, the ``--top-k`` best meshes among
   those that beat the domain's best so far when they were made (the first
   entry to beat is the noise-free mesh of the starting networks);
3. replays the kept meshes (``replay.replay_mesh``, the dataset extraction of
   issue #3) into rows for pi_a .. pi_d (or, with ``--rows decisions``, takes the
   decisions the networks made in those episodes, recorded by the engine) and
   fine-tunes the current networks on them (focal loss / MSE as SL, small
   learning rate); with ``--credit local`` it instead fine-tunes on every
   episode's decisions whose neighbourhood came out better than in the
   noise-free mesh (``local_reward``: eqs. 11-12 restricted to a disc);
4. evaluates the noise-free policy on the training domains and on separate
   validation domains (R_fin, EP fraction, mean scaled Jacobian).

The weights of the round with the best validation R_fin are exported
(``policy/weights/rl.npz`` by default); a PNG plots R_fin, EP fraction and mean
scaled Jacobian by round. Episodes run in ``--workers`` processes; the run
resumes from its checkpoint directory (``--resume``, on by default) and is
seeded (domains, noise, batch order). Meshes are scored as ``quadfront mesh``
makes them (fallbacks, smoothing and re-patching included: what a user gets).
"""
from __future__ import annotations

import json
import shutil
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..policy import net as policy_net
from .data import _parse, default_cache, family_of, make_domain
from .rl_rows import Store, credited_rows, decision_rows, replay_entry

#: salt of the validation domains' seed (never the training domains')
VAL_SALT = 7919


@dataclass
class Args:
    """Options of ``quadfront train rl``."""

    sl: str = ""
    """starting weights (default: the shipped policy/weights/sl.npz)"""
    out: str = ""
    """weights .npz to write (default: the package's policy/weights/rl.npz)"""
    checkpoint: str = ""
    """checkpoint directory (default CACHE/rl-SEED)"""
    resume: bool = True
    """continue from the checkpoint directory when it holds a run"""
    seed: int = 1
    """seed of the domains, the noise and the batch order"""
    domains: int = 48
    """training domains (random, the mix of `quadfront train data`)"""
    val_domains: int = 16
    """validation domains (another seed) that choose the exported round"""
    rounds: int = 20
    """rounds of (episodes, store, retraining)"""
    episodes: int = 8
    """noisy episodes per domain and round"""
    top_k: int = 4
    """meshes kept per domain"""
    workers: int = 2
    """episode processes"""
    epochs: int = 2
    """passes over the kept meshes' rows per round and network"""
    lr: float = 1e-4
    """peak learning rate of the fine-tuning (AdamW, one cycle per round)"""
    batch: int = 512
    """rows per step"""
    weight_decay: float = 1e-4
    """AdamW weight decay"""
    gamma: float = 2.0
    """focal loss focusing parameter"""
    eta: float = 0.99
    """weight of the network's probabilities against the Dirichlet noise"""
    alpha: float = 0.05
    """Dirichlet concentration"""
    sigma2: float = 1e-4
    """variance of the Gaussian noise on pi_c / pi_d outputs"""
    explore: str = "sample"
    """pi_a / pi_b actions of an episode: "sample" them from the noisy probabilities (paper
    eq. 9) or take the most probable ("greedy": only close calls change)"""
    threads: int = 2
    """torch CPU threads"""
    max_quads: int = 1500
    """skip training domains whose noise-free mesh has more quads (episode time)"""
    min_sj: float = 0.75
    """skip training domains whose SL mesh has a lower mean scaled Jacobian or needed the
    region-split last resort (their meshes are the fallbacks', nothing to learn from)"""
    floor: float = 0.5
    """a kept mesh's quad below this scaled Jacobian gives no pi_b / pi_c / pi_d row (replay)"""
    credit: str = "mesh"
    """what a round learns from: "mesh" (Algorithm 2: the kept meshes, as ``--rows`` says) or
    "local" (every episode's decisions whose neighbourhood, ``--radius`` element sizes, came
    out better than in the noise-free mesh: a reward per decision; implies decision rows)"""
    radius: float = 2.0
    """--credit local: radius of a decision's neighbourhood, in element sizes"""
    margin: float = 0.0
    """--credit local: how much better a neighbourhood must be for its decisions to count"""
    rows: str = "replay"
    """rows of a kept mesh: "replay" (the dataset extraction of issue #3 over the final mesh)
    or "decisions" (the episode's own network decisions as the engine made them: pi_a's
    verdicts, the types and new vertices the guard accepted)"""
    sl_data: str = ""
    """SL dataset whose rows are mixed into every retraining (default: the newest in the cache;
    "none" for none) so the networks do not forget what the teacher taught them"""
    sl_mix: float = 1.0
    """SL rows per kept-mesh row in each retraining"""
    input_noise: float = 0.0
    """Gaussian noise on the state inputs in each retraining, as ``train sl --input-noise``
    (measured: 0.3 made every round worse than SL on validation; none beats SL by round 1)"""
    time_budget: float = 0.0
    """stop after the round that passes this many minutes (0: no limit)"""
    plot: str = ""
    """PNG of R_fin / EP / scaled Jacobian by round (default CHECKPOINT/rl-rounds.png)"""


# ---------------------------------------------------------------- episodes (worker side)

_CACHE: dict = {}


def _weights(path: str):
    key = (path, Path(path).stat().st_mtime_ns)
    if _CACHE.get("wkey") != key:
        _CACHE["wkey"] = key
        _CACHE["w"] = policy_net.load_weights(path)
    return _CACHE["w"]


def _domain(spec: tuple[str, int, int]):
    if spec not in _CACHE:
        _CACHE[spec] = make_domain(*spec)
    return _CACHE[spec]


def episode(job: tuple, policy: str = "sl", extra: tuple = ()) -> dict:
    """Mesh one domain with the weights at ``path``; noise (eta, alpha, sigma2) or None.

    ``job`` is (path, domain index, domain spec, episode seed, noise[, record]): the noise is
    seeded by the episode seed, and with ``record`` the learned policy's decisions come back
    as ``rows`` (``decision_rows``). ``policy`` is a registered policy running the learned
    kernel's arrays (``PolicyWeights.arrays(noise)``) followed by ``extra`` arrays (a policy
    wrapping the learned kernel, as experiments/rl_explore.py's counterfactual one).
    Returns the scores and, for a valid mesh, its arrays in ``teacher.TeacherMesh`` form.
    """
    from ..errors import QuadfrontError
    from ..domain import unit_frame
    from ..meshing import mesh
    from ..policy.learned import Recording, seed_noise

    path, d, spec, ep_seed, noise, *record = job
    dom, size = _domain(spec)
    w = _weights(path)
    seed_noise(int(ep_seed))
    t0 = time.perf_counter()
    try:
        log = Recording(w.arrays(noise) + tuple(extra))
        # the greedy clean-up, with which rl.npz was trained (pinned: the default may change)
        m = mesh(dom, size, policy=policy, weights=log, validate=False, cleanup="greedy")
    except QuadfrontError as exc:
        return {"dom": d, "seed": ep_seed, "valid": False, "error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - a bug the noise found: counted, training goes on
        return {"dom": d, "seed": ep_seed, "valid": False, "error": f"{type(exc).__name__}: {exc}",
                "crash": True}
    rep = m.report()
    valid = not m.validate()
    steps = max(rep.get("steps", 0), 1)
    out = {"dom": d, "seed": ep_seed, "valid": valid, "r_fin": float(rep["r_fin"] or 0.0),
           "ep_frac": float(rep["ep_frac"]), "sj_mean": float(rep["sj_mean"]),
           "quads": int(len(m.quads)), "time_s": time.perf_counter() - t0,
           "rules_fallback": rep["fallbacks"].get("rules_fallback", 0) / steps,
           "region_split": int(rep["fallbacks"].get("region_split", 0)
                               + rep["fallbacks"].get("region_split_fine", 0))}
    if valid:
        out["mesh"] = {"points": m.points, "quads": m.quads, "region": np.asarray(m.region),
                       "n_seeds": len(m.seeds.points), "loops": m.seeds.loops,
                       "seed_size": np.asarray(m.seeds.size, float), "size": float(size)}
        if record and record[0]:
            out["rows"] = decision_rows(log.rows(), unit_frame(dom.bounds))
    return out


def usable(rec: dict, args: Args) -> bool:
    """A domain to train or validate on: its noise-free mesh is valid, at most ``max_quads``,
    of mean scaled Jacobian >= ``min_sj`` and without the region-split last resort."""
    return bool(rec.get("valid") and rec["quads"] <= args.max_quads
                and rec["sj_mean"] >= args.min_sj and not rec["region_split"])


def sl_alphas(sl_rows: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The SL dataset's class weights of pi_a and pi_b (``train_sl.class_weights``)."""
    from .train_sl import class_weights

    return {k: class_weights(sl_rows[f"y_{k}"], n) for k, n in (("a", 2), ("b", 4))}


def summary(recs: Sequence[dict]) -> dict:
    """Counts and means of a set of episode records: valid meshes, R_fin, EP fraction, SJ."""
    ok = [r for r in recs if r.get("valid")]
    return {"valid": len(ok), "n": len(recs), "crashes": sum(bool(r.get("crash")) for r in recs),
            "r_fin": float(np.mean([r["r_fin"] for r in ok])) if ok else None,
            "ep_frac": float(np.mean([r["ep_frac"] for r in ok])) if ok else None,
            "sj_mean": float(np.mean([r["sj_mean"] for r in ok])) if ok else None,
            "rules_fallback": float(np.mean([r["rules_fallback"] for r in ok])) if ok else None}


def fine_tune(layers: dict, rows: dict[str, np.ndarray], args: Args, rnd: int,
               alphas: dict | None = None) -> tuple[dict, dict]:
    """Fine-tune each network on the rows (from its current layers); new layers and row counts.

    pi_a / pi_b train with the SL focal loss and its class weights ``alphas[k]`` (the SL
    dataset's; else the rows'): their exported logits are prior-corrected
    (``train_sl.prior_corrected``), so the correction is undone before and redone after.
    """
    import torch

    from .nets import PolicyNet
    from .train_sl import Args as SLArgs
    from .train_sl import class_weights, prior_corrected, train_net

    sl_args = SLArgs(epochs=args.epochs, batch=args.batch, lr=args.lr,
                     weight_decay=args.weight_decay, gamma=args.gamma, seed=args.seed + 101 * rnd,
                     input_noise=args.input_noise)
    torch.manual_seed(args.seed + 101 * rnd)
    new, counts = {}, {}
    for k in policy_net.NET_NAMES:
        x, y = rows.get(f"x_{k}"), rows.get(f"y_{k}")
        counts[k] = 0 if x is None else len(x)
        if x is None or len(x) < 64 or (k in "ab" and len(np.unique(y)) < 2):
            new[k] = layers[k]          # too few rows for this network: keep it
            continue
        alpha = None
        start = layers[k]
        if k in "ab":
            alpha = (alphas or {}).get(k)
            if alpha is None:
                alpha = class_weights(y, layers[k][-1][1].shape[0])
            start = prior_corrected(layers[k], 1.0 / alpha)      # back to the trained logits
        model = PolicyNet.from_layers(k, start)
        model = train_net(k, x, y, sl_args, init=model, progress=False, alpha=alpha)
        new[k] = [(w.numpy(), b.numpy()) for w, b in model.layers()]
        if alpha is not None:
            new[k] = prior_corrected(new[k], alpha)
    return new, counts


def load_sl_rows(spec: str) -> dict[str, np.ndarray] | None:
    """The SL dataset's rows (``spec``: a path, "" for the newest in the cache, "none")."""
    if spec == "none":
        return None
    from .replay import load_dataset

    if spec:
        path = Path(spec)
    else:
        found = sorted(default_cache().glob("sl-dataset-v*.npz"), key=lambda p: p.stat().st_mtime)
        if not found:
            print("no SL dataset in the cache (`quadfront train data`): retraining on the kept "
                  "meshes' rows alone")
            return None
        path = found[-1]
    rows, _ = load_dataset(path)
    print(f"mixing SL rows from {path}")
    return {k: v for k, v in rows.items() if k.startswith(("x_", "y_"))}


def mix_rows(rows: dict, sl: dict, ratio: float, rng: np.random.Generator) -> dict:
    """rows plus ``ratio`` times as many SL rows per network (a fresh sample each round)."""
    out = dict(rows)
    for k in policy_net.NET_NAMES:
        n = min(len(sl[f"x_{k}"]), int(ratio * len(rows[f"x_{k}"])))
        if n:
            pick = rng.choice(len(sl[f"x_{k}"]), n, replace=False)
            out[f"x_{k}"] = np.concatenate([rows[f"x_{k}"], sl[f"x_{k}"][pick]])
            out[f"y_{k}"] = np.concatenate([rows[f"y_{k}"], sl[f"y_{k}"][pick]])
    return out


def _plot(history: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = [h["round"] for h in history]
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.4))
    for key, title, a in (("r_fin", "R_fin (eq. 13)", ax[0]), ("ep_frac", "EP fraction", ax[1]),
                          ("sj_mean", "mean scaled Jacobian", ax[2])):
        a.plot(r, [h["train"][key] for h in history], "o-", label="training domains")
        a.plot(r, [h["val"][key] for h in history], "s-", label="validation domains")
        if key == "r_fin":
            a.plot(r, [h["store_r_fin"] for h in history], "^--", label="kept meshes (best)")
        a.set_title(title)
        a.set_xlabel("round (0 = SL)")
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(args: Args) -> dict:
    """Algorithm 2 with a top-K store; returns the history by round.

    The exported weights are the fine-tuned round (>= 1) with the best validation R_fin,
    whether or not it beats the SL networks (round 0): the printout says which.
    """
    import concurrent.futures as cf
    import multiprocessing as mp

    import torch

    from quadfront.progress import bar as progress_bar

    torch.set_num_threads(args.threads)
    t_start = time.perf_counter()
    ck = Path(args.checkpoint) if args.checkpoint else default_cache() / f"rl-{args.seed}"
    ck.mkdir(parents=True, exist_ok=True)
    sl_path = Path(args.sl) if args.sl else policy_net.default_path("sl")
    out = Path(args.out) if args.out else policy_net.default_path("rl")
    state_file = ck / "state.json"
    cur = ck / "current.npz"
    best_file = ck / "best.npz"
    train_specs = [(family_of(args.seed, i), args.seed, i) for i in range(args.domains)]
    vseed = args.seed + VAL_SALT
    val_specs = [(family_of(vseed, i), vseed, i) for i in range(args.val_domains)]
    noise = (args.eta, args.alpha, args.sigma2) + ((1.0,) if args.explore == "greedy" else ())
    sl_rows = load_sl_rows(args.sl_data)
    alphas = None if sl_rows is None else sl_alphas(sl_rows)
    ctx = mp.get_context("spawn")
    pool = cf.ProcessPoolExecutor(max_workers=max(1, args.workers), mp_context=ctx)

    def run_jobs(jobs: list, desc: str) -> list[dict]:
        res = []
        with progress_bar(total=len(jobs), desc=desc, unit="mesh", leave=False) as bar:
            for r in pool.map(episode, jobs, chunksize=1):
                res.append(r)
                bar.update()
        return res

    def evaluate(path: Path) -> tuple[list[dict], list[dict]]:
        td = state.get("domains", range(len(train_specs)))
        tr = run_jobs([(str(path), d, train_specs[d], 0, None) for d in td], "eval")
        vd = state.get("val_domains", range(len(val_specs)))
        va = run_jobs([(str(path), d, val_specs[d], 0, None) for d in vd], "val")
        return tr, va

    state: dict = {}
    base: dict[int, dict] = {}          # --credit local: the current networks' noise-free meshes
    try:
        state, store = _start(args, evaluate, cur, sl_path, ck, base, t_start)
        doms = state["domains"]
        print(f"training domains: {len(doms)} of {args.domains} "
              f"(families {sorted({train_specs[d][0] for d in doms})}); validation: "
              f"{len(state.get('val_domains', val_specs))} of {len(val_specs)}")
        rows_cache: dict[int, dict] = {}
        while state["round"] < args.rounds:
            rnd = state["round"] + 1
            t0 = time.perf_counter()
            rng = np.random.default_rng([args.seed, rnd])
            record = args.rows == "decisions" or args.credit == "local"
            jobs = [(str(cur), d, train_specs[d], int(rng.integers(1, 2**62)), noise, record)
                    for d in doms for _ in range(args.episodes)]
            recs = run_jobs(jobs, f"round {rnd} episodes")
            kept = sum(store.offer(r) for r in recs)
            merged = _round_rows(args, recs, store, rows_cache, base, pool, run_jobs, cur,
                                 train_specs, doms)
            layers = policy_net.load_weights(cur).layers()
            if merged and sl_rows is not None:
                merged = mix_rows(merged, sl_rows, args.sl_mix,
                                  np.random.default_rng([args.seed, rnd, 3]))
            if merged:
                layers, counts = fine_tune(layers, merged, args, rnd, alphas)
                policy_net.save_weights(cur, layers, training={"rl_round": rnd, "args": asdict(args)},
                                        metrics={}, policy="rl")
            else:
                counts = {}
            tr, va = evaluate(cur)
            base = {r["dom"]: r for r in tr if r.get("valid")}
            h = {"round": rnd, "train": summary([r for r in tr if r["dom"] in doms]),
                 "val": summary(va), "store_r_fin": float(np.mean(list(store.best.values()))),
                 "kept": kept, "episodes": len(recs),
                 "episode_summary": summary(recs), "rows": counts,
                 "time_s": time.perf_counter() - t0}
            state["history"].append(h)
            state["round"] = rnd
            shutil.copyfile(cur, ck / f"round-{rnd:03d}.npz")   # every round's weights (~0.3 MB)
            if (h["val"]["r_fin"] or -1) > (state["best_val"] or -1) and \
                    h["val"]["valid"] == len(state.get("val_domains", val_specs)):
                state["best_val"], state["best_round"] = h["val"]["r_fin"], rnd
                shutil.copyfile(cur, best_file)
            store.save(ck / "store")
            state_file.write_text(json.dumps(state))
            _print_round(h)
            if args.time_budget and (time.perf_counter() - t_start) / 60 > args.time_budget:
                print(f"time budget of {args.time_budget:g} min reached after round {rnd}")
                break
    finally:
        pool.shutdown(cancel_futures=True)
    _export(args, state, ck, best_file, out)
    return state


def _start(args: Args, evaluate, cur: Path, sl_path: Path, ck: Path, base: dict,
           t_start: float) -> tuple[dict, Store]:
    """The run's state and store: resumed from the checkpoint ``ck``, or round 0 (the SL
    networks evaluated, their meshes the bar each domain's store must beat)."""
    state_file, best_file = ck / "state.json", ck / "best.npz"
    if args.resume and state_file.exists() and cur.exists():
        state = json.loads(state_file.read_text())
        store = Store.load(ck / "store")
        print(f"resuming {ck}: {state['round']} rounds done")
    else:
        shutil.copyfile(sl_path, cur)
        tr, va = evaluate(cur)
        keep = [usable(r, args) for r in tr]
        vkeep = [usable(r, args) for r in va]
        base.update({r["dom"]: r for r, k in zip(tr, keep, strict=True) if k})
        va = [r for r, k in zip(va, vkeep, strict=True) if k]
        store = Store(args.top_k)
        for r, k in zip(tr, keep, strict=True):
            if k:
                store.best[r["dom"]] = r["r_fin"]   # the SL mesh is the bar to beat
        hist0 = {"round": 0, "train": summary([r for r, k in zip(tr, keep, strict=True) if k]),
                 "val": summary(va),
                 "store_r_fin": float(np.mean(list(store.best.values()))), "kept": 0,
                 "episodes": 0, "time_s": time.perf_counter() - t_start}
        state = {"round": 0, "domains": [d for d, k in enumerate(keep) if k],
                 "val_domains": [d for d, k in enumerate(vkeep) if k],
                 "history": [hist0], "best_val": None, "best_round": 0,
                 "sl_val": hist0["val"]["r_fin"],
                 "args": asdict(args), "sl": str(sl_path)}
        shutil.copyfile(cur, best_file)
        store.save(ck / "store")
        state_file.write_text(json.dumps(state))
        _print_round(hist0)
    return state, store


def _round_rows(args: Args, recs: list, store: Store, rows_cache: dict, base: dict, pool,
                run_jobs, cur: Path, train_specs: list, doms: list) -> dict:
    """The rows a round fine-tunes on: the kept meshes' (replayed, or their own decisions
    with ``--rows decisions``), or the episodes' credited decisions (``--credit local``)."""
    entries = store.all() if args.credit == "mesh" else []
    for e in entries:
        if "rows" in e:             # --rows decisions: the episode's own
            rows_cache[id(e)] = e["rows"]
    todo = [e for e in entries if id(e) not in rows_cache]
    jobs_r = [(e, args.floor) for e in todo]
    for e, rows in zip(todo, pool.map(replay_entry, jobs_r, chunksize=1), strict=True):
        rows_cache[id(e)] = rows
    live = {id(e) for e in entries}
    for key in [k for k in rows_cache if k not in live]:
        del rows_cache[key]
    if args.credit == "local":
        if not base:                # resumed: the current networks' noise-free meshes
            base.update({r["dom"]: r for r in run_jobs(
                [(str(cur), d, train_specs[d], 0, None) for d in doms], "eval")
                if r.get("valid")})
        parts = [credited_rows(r, base[r["dom"]], args.radius * r["mesh"]["size"],
                               args.margin)
                 for r in recs if r.get("valid") and r["dom"] in base]
    else:
        parts = [rows_cache[id(e)] for e in entries]
    merged = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]} \
        if parts else {}
    return merged


def _export(args: Args, state: dict, ck: Path, best_file: Path, out: Path) -> None:
    """The best round's weights to ``out`` with the run's history, and the plot."""
    plot = Path(args.plot) if args.plot else ck / "rl-rounds.png"
    _plot(state["history"], plot)
    w = policy_net.load_weights(best_file)
    training = {"from": Path(state["sl"]).name, "best_round": state["best_round"],
                "rounds": state["round"], "args": asdict(args),
                "history": [{k: v for k, v in h.items() if k != "episode_summary"}
                            for h in state["history"]]}
    policy_net.save_weights(out, w.layers(), training=training,
                            metrics={"validation": state["history"][state["best_round"]]["val"]},
                            policy="rl")
    sl_val, best = state.get("sl_val"), state["best_val"]
    verdict = ("no fine-tuned round yet: the weights are the SL copy" if best is None else
               f"best fine-tuned round {state['best_round']}: validation R_fin {best:.4f} vs "
               f"SL {sl_val:.4f} ({'beats' if best > sl_val else 'does not beat'} SL)")
    print(f"weights: {out} ({verdict}); plot: {plot}; checkpoint: {ck}")


def _print_round(h: dict) -> None:
    def f(s: dict) -> str:
        if s["r_fin"] is None:
            return f"valid {s['valid']}/{s['n']}"
        return (f"R_fin {s['r_fin']:.4f}  EP {100 * s['ep_frac']:5.2f}%  SJ {s['sj_mean']:.3f}  "
                f"valid {s['valid']}/{s['n']}")
    print(f"round {h['round']:2d}  train: {f(h['train'])}  |  val: {f(h['val'])}  |  "
          f"kept {h['kept']} of {h['episodes']}  ({h['time_s']:.0f} s)", flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """``quadfront train rl``."""
    run(_parse(argv, Args, "quadfront train rl", __doc__ or ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
