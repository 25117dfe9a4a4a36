"""Expert iteration for the learned clean-up's scorer (``improve.learned_cleanup``).

    quadfront train cleanup [--domains 120] [--val-domains 24] [--rounds 1] [--workers 2] ...

Every edit of the clean-up has an exact, immediate reward (the change of the energy of
``improve.edits``), so the search itself is the expert: searched widely, a chain of EP-neutral
edits that ends in a lower energy labels every edit on it as good and every other edit it
tried as not. The scorer learns those labels; searching narrowly with it finds the chains the
wide search found at a fraction of its cost, and a wider search *guided* by it reaches chains
the unguided one ran out of budget before (self-play: its own searches make the next round's
labels). The run:

1. **Front meshes.** ``--domains`` random training domains and ``--val-domains`` validation
   domains (another seed), half from ``bench.fuzz``'s families, half from the mix of
   ``quadfront train data`` (paper-style polygons, plates with holes, blobs, orthogonal,
   shared-curve and exterior domains), meshed with the rules policy; the mesh the pipeline
   hands to its clean-up is kept (``cleanup_data.capture``).
2. **Round 0, the teacher:** the unguided search (``--teacher-depth``, ``--teacher-budget``)
   on every training front mesh; its nodes' candidates with their labels are the rows.
3. **Training:** a residual MLP (``--width``, ``--blocks``) on all rows so far, binary
   cross-entropy, AdamW, standardisation folded into the first layer.
4. **Rounds 1..:** the search guided by the last scorer with the wide beam
   (``--wide-beam``, ``--wide-depth``, ``--wide-budget``) makes new rows; retrain on all.
5. **Validation:** after each training the clean-up as ``quadfront mesh`` runs it (the
   default beam) on the validation front meshes: EP, close pairs, boundary irregularity,
   scaled Jacobian; the round with the lowest energy per vertex is exported.

Seeded (domains, batch order, initialisation), resumable (``--checkpoint``: the front meshes,
rows and weights of each round), rollouts in ``--workers`` processes, progress printed.
"""
from __future__ import annotations

import json
import multiprocessing as mp
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..improve import learned_cleanup as lc
from ..policy import cleanup_net
from .cleanup_data import FrontMesh, capture, load_fronts, save_fronts
from .data import _parse, default_cache, family_of, make_domain

#: salt of the validation domains' seed (never the training domains')
VAL_SALT = 104729
#: relative margin of validation energy by which a later round must beat an earlier one
TIE = 0.005


@dataclass
class Args:
    """Options of ``quadfront train cleanup``."""

    out: str = ""
    """weights .npz to write (default: the package's policy/weights/cleanup.npz)"""
    checkpoint: str = ""
    """checkpoint directory (default CACHE/cleanup-SEED)"""
    resume: bool = True
    """continue from the checkpoint directory when it holds a run"""
    seed: int = 1
    """seed of the domains, the batch order and the initialisation"""
    domains: int = 120
    """training domains"""
    val_domains: int = 24
    """validation domains (another seed) that choose the exported round"""
    rounds: int = 1
    """guided rounds after the teacher's"""
    workers: int = 2
    """rollout processes"""
    teacher_depth: int = 4
    """edits per chain of the teacher's search"""
    teacher_budget: int = 800
    """candidates per teacher search"""
    wide_beam: str = "8,6,4,3,2"
    """candidates followed per level by the guided searches that make rows"""
    wide_depth: int = 5
    """edits per chain of those searches"""
    wide_budget: int = 300
    """candidates per such search"""
    width: int = 32
    """scorer width"""
    blocks: int = 2
    """residual blocks"""
    epochs: int = 20
    """passes over the rows per training"""
    lr: float = 2e-3
    """peak learning rate (AdamW, one cycle)"""
    batch: int = 1024
    """rows per step"""
    threads: int = 1
    """torch CPU threads"""
    min_quads: int = 300
    """fewest quads a training domain aims at"""
    max_quads: int = 2500
    """most quads a training domain aims at"""
    greedy_first: bool = True
    """make the rows on the EPs the greedy pass leaves (the searches then see the hard EPs)"""


# ---------------------------------------------------------------- front meshes


def _domain(seed: int, i: int, quads: tuple[float, float]):
    """Domain i of a seed: even i from bench.fuzz's families, odd from the SL mix."""
    if i % 2 == 0:
        from ..bench import fuzz

        fams = list(fuzz.FAMILIES)
        s = fuzz.sample(np.random.default_rng([seed, i]), fams[(i // 2) % len(fams)],
                        seed=seed, index=i, quads=quads, coarse_share=0.0)
        return s.name, fuzz.to_geojson(s), s.size
    fam = family_of(seed, i)
    dom, size = make_domain(fam, seed, i)
    return f"{fam}-{seed}-{i}", dom, size


def _front_task(task) -> FrontMesh | None:
    seed, i, quads = task
    try:
        name, dom, size = _domain(seed, i, quads)
        return capture(dom, size, name)
    except Exception:  # noqa: BLE001 - a domain that does not mesh is left out
        return None


def fronts(seed: int, n: int, path: Path, workers: int, quads: tuple[float, float]
           ) -> list[FrontMesh]:
    """The front meshes of ``n`` random domains of ``seed`` (cached at ``path``)."""
    if path.is_file():
        return load_fronts(path)
    tasks = [(seed, i, quads) for i in range(n)]
    out = [f for f in _pool_map(_front_task, tasks, workers, f"front meshes (seed {seed})")
           if f is not None and len(f.quads)]
    save_fronts(path, out)
    return out


# ---------------------------------------------------------------- rollouts


def _rows_task(task):
    """(features, labels, stats) of one front mesh's clean-up searches."""
    front, weights, depth, beam, budget, greedy_first = task
    scorer = None
    if weights:
        scorer = cleanup_net.load_scorer(weights, lc.FEATURE_SCHEMA, len(lc.FEATURES))
    record: list = []
    m = front.pipeline_mesh()
    lc.reduce_eps_learned(m.points, m.quads, m.region, m.fixed(), scorer=scorer,
                          record=record, depth=depth, beam=beam, budget=budget,
                          found=1000, threshold=-np.inf, greedy_first=greedy_first)
    if not record:
        return np.zeros((0, len(lc.FEATURES)), np.float32), np.zeros(0, np.float32)
    x = np.concatenate([r[0] for r in record if len(r[0])] or
                       [np.zeros((0, len(lc.FEATURES)), np.float32)])
    y = np.concatenate([r[1] for r in record if len(r[1])] or [np.zeros(0, np.float32)])
    return x, y


def _eval_task(task) -> dict:
    """The validation numbers of one front mesh cleaned up with ``weights`` (None: greedy)."""
    from ..improve import pipeline
    from ..quality import report

    front, weights = task
    m = front.pipeline_mesh()
    t0 = time.perf_counter()
    if weights is None:
        pipeline.clean_up(m, "greedy")
    else:
        scorer = cleanup_net.load_scorer(weights, lc.FEATURE_SCHEMA, len(lc.FEATURES))
        m.points, m.quads, m.region, m.cleanup_edits = lc.reduce_eps_learned(
            m.points, m.quads, m.region, m.fixed(), scorer=scorer)
        m.compact()
    dt = time.perf_counter() - t0
    r = report(m.points, m.quads)
    return {"name": front.name, "ep": r["ep_frac"], "cep": r["cep_frac"],
            "birr": r["boundary_irregular_frac"], "sj_worst": r["sj_worst"],
            "sj_mean": r["sj_mean"], "time_s": dt}


def _pool_map(fn, tasks: list, workers: int, label: str) -> list:
    t0 = time.perf_counter()
    out = []
    if workers <= 1:
        for k, t in enumerate(tasks):
            out.append(fn(t))
            _progress(label, k + 1, len(tasks), t0)
        return out
    with mp.get_context("spawn").Pool(workers) as pool:
        for k, r in enumerate(pool.imap(fn, tasks)):
            out.append(r)
            _progress(label, k + 1, len(tasks), t0)
    return out


def _progress(label: str, k: int, n: int, t0: float) -> None:
    end = "\n" if k == n else "\r"
    print(f"  {label}: {k}/{n} ({time.perf_counter() - t0:.0f} s)", end=end, flush=True,
          file=sys.stderr)


# ---------------------------------------------------------------- training


def train_scorer(x: np.ndarray, y: np.ndarray, args: Args, seed: int) -> list:
    """A residual MLP fit to the rows (BCE); its layers with the standardisation folded."""
    import torch
    from torch import nn

    from .nets import NetConfig, PolicyNet

    torch.manual_seed(seed)
    torch.set_num_threads(args.threads)
    model = PolicyNet(NetConfig(name="a", in_dim=x.shape[1], width=args.width,
                                blocks=args.blocks))
    model.head = nn.Linear(args.width, 1)
    mean = x.mean(axis=0)
    std = x.std(axis=0)
    std[std < 1e-6] = 1.0
    model.in_mean.copy_(torch.from_numpy(mean.astype(np.float32)))
    model.in_std.copy_(torch.from_numpy(std.astype(np.float32)))
    xt = torch.from_numpy(x.astype(np.float32))
    yt = torch.from_numpy(y.astype(np.float32))
    pos = float(yt.mean()) if len(yt) else 0.5
    weight = torch.tensor((1 - pos) / max(pos, 1e-3))  # balance the classes
    steps = max(1, args.epochs * ((len(xt) + args.batch - 1) // args.batch))
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=steps)
    gen = torch.Generator().manual_seed(seed)
    loss_fn = nn.BCEWithLogitsLoss(pos_weight=weight)
    model.train()
    for _epoch in range(args.epochs):
        perm = torch.randperm(len(xt), generator=gen)
        for s in range(0, len(xt), args.batch):
            idx = perm[s:s + args.batch]
            loss = loss_fn(model(xt[idx])[:, 0], yt[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    model.eval()
    return [(w.numpy(), b.numpy()) for w, b in model.layers()]


def _energy(rows: list[dict]) -> float:
    """Mean over meshes of (W_EP EP + close pairs + W_BOUNDARY boundary irregular) per vertex."""
    return float(np.mean([lc.W_EP * r["ep"] + r["cep"] + lc.W_BOUNDARY * r["birr"]
                          for r in rows]))


def _summary(rows: list[dict]) -> dict:
    keys = ("ep", "cep", "birr", "sj_worst", "sj_mean")
    out = {k: float(np.mean([r[k] for r in rows])) for k in keys}
    out["time_s"] = float(sum(r["time_s"] for r in rows))
    out["energy"] = _energy(rows)
    return out


def run(args: Args) -> Path:
    """The whole run (module docstring); returns the weights file written."""
    cache = Path(args.checkpoint) if args.checkpoint else default_cache() / f"cleanup-{args.seed}"
    if cache.exists() and not args.resume:
        import shutil

        shutil.rmtree(cache)
    cache.mkdir(parents=True, exist_ok=True)
    log_path = cache / "log.json"
    log = json.loads(log_path.read_text()) if log_path.is_file() else {"rounds": []}
    quads = (float(args.min_quads), float(args.max_quads))
    t0 = time.perf_counter()
    train = fronts(args.seed, args.domains, cache / "fronts-train.npz", args.workers, quads)
    val = fronts(args.seed + VAL_SALT, args.val_domains, cache / "fronts-val.npz",
                 args.workers, quads)
    log["minutes"] = log.get("minutes", 0.0) + (time.perf_counter() - t0) / 60
    t0 = time.perf_counter()
    print(f"front meshes: {len(train)} training ({sum(len(f.quads) for f in train)} quads), "
          f"{len(val)} validation", flush=True)
    if "greedy" not in log:
        log["greedy"] = _summary(_pool_map(_eval_task, [(f, None) for f in val], args.workers,
                                           "validation, greedy"))
        log_path.write_text(json.dumps(log, indent=1))
    print(f"validation, greedy: {_fmt(log['greedy'])}", flush=True)
    xs, ys = [], []
    weights = None
    wide = tuple(int(b) for b in args.wide_beam.split(","))
    for k in range(args.rounds + 1):
        rows_path = cache / f"rows-{k}.npz"
        w_path = cache / f"weights-{k}.npz"
        if rows_path.is_file():
            with np.load(rows_path) as z:
                x, y = z["x"], z["y"]
        else:
            if k == 0:
                tasks = [(f, None, args.teacher_depth, None, args.teacher_budget,
                          args.greedy_first) for f in train]
            else:
                tasks = [(f, str(weights), args.wide_depth, wide, args.wide_budget,
                          args.greedy_first) for f in train]
            got = _pool_map(_rows_task, tasks, args.workers, f"round {k} searches")
            x = np.concatenate([g[0] for g in got])
            y = np.concatenate([g[1] for g in got])
            np.savez_compressed(rows_path, x=x, y=y)
        xs.append(x)
        ys.append(y)
        if not w_path.is_file():
            layers = train_scorer(np.concatenate(xs), np.concatenate(ys), args, args.seed + k)
            cleanup_net.save_scorer(w_path, layers, lc.FEATURE_SCHEMA)
        weights = w_path
        if len(log["rounds"]) <= k:
            summary = _summary(_pool_map(_eval_task, [(f, str(w_path)) for f in val],
                                         args.workers, f"validation, round {k}"))
            summary.update(rows=int(len(x)), positive=float(np.mean(y)) if len(y) else 0.0)
            log["rounds"].append(summary)
            log_path.write_text(json.dumps(log, indent=1))
        log["minutes"] = log.get("minutes", 0.0) + (time.perf_counter() - t0) / 60
        t0 = time.perf_counter()
        log_path.write_text(json.dumps(log, indent=1))
        print(f"round {k}: {len(x)} rows ({np.mean(y):.1%} positive); validation "
              f"{_fmt(log['rounds'][k])}", flush=True)
    energies = [r["energy"] for r in log["rounds"]]
    # a later round must beat the earlier ones by TIE: within that, the earliest is kept
    best = next(k for k, e in enumerate(energies) if e <= min(energies) * (1 + TIE))
    out = Path(args.out) if args.out else cleanup_net.default_path()
    with np.load(cache / f"weights-{best}.npz", allow_pickle=False) as z:
        params, table = z["params"], z["table"]
    layers = [(params[o:o + m * n].reshape(m, n), params[o + m * n:o + m * n + m])
              for o, m, n in table.tolist()]
    kept = {k: v for k, v in asdict(args).items() if k not in ("out", "checkpoint", "resume")}
    training = {"command": ("quadfront train cleanup " + _argv(args)).strip(), "args": kept,
                "round": best, "front_meshes": len(train),
                "quads": int(sum(len(f.quads) for f in train)),
                "rows": int(sum(len(x) for x in xs[:best + 1])), "minutes": log["minutes"]}
    metrics = {"validation_greedy": log["greedy"], "validation": log["rounds"][best]}
    cleanup_net.save_scorer(out, layers, lc.FEATURE_SCHEMA, training, metrics)
    print(f"round {best} chosen; wrote {out}", flush=True)
    return out


def _fmt(s: dict) -> str:
    return (f"EP {s['ep']:.3%}, close pairs {s['cep']:.3%}, boundary irregular "
            f"{s['birr']:.3%}, SJ worst {s['sj_worst']:.3f} mean {s['sj_mean']:.4f}, "
            f"{s['time_s']:.1f} s")


def _argv(args: Args) -> str:
    default = Args()
    parts = []
    for k, v in asdict(args).items():
        if v != getattr(default, k) and k not in ("out", "checkpoint", "resume"):
            parts.append(f"--{k.replace('_', '-')} {v}")
    return " ".join(parts)


def main(argv=None) -> int:
    args = _parse(argv, Args, "quadfront train cleanup", __doc__ or "")
    run(args)
    return 0
