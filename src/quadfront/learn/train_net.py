"""``quadfront train net``: the ranking policy's network, by imitation then expert iteration.

``--teacher final`` (the default). Round 0 meshes the training domains with the rules
(``quadfront.mesh``: front, smoothing, repatches, clean-up) and replays the advancing front
over each finished mesh (``learn.net_replay``): at every step the candidate that makes the
teacher's quad is the label, and a network is fit to pick it (a softmax over the step's
candidates: supervised learning). Every later round is one step of expert iteration: each
domain is meshed ``--episodes`` times with the last network, its own mesh and search
episodes that take its close calls either way (``quadfront.search``); per domain the best
finished mesh so far by ``R_fin`` (the rules' included) becomes the teacher, and the network
is refit on its replay. The search proposes, ``R_fin`` selects, the network distils.

``--teacher rules``: round 0 imitates the rules' own steps (their choice among the
candidates), later rounds record the states the network visits, labelled by the rules'
choice there (DAgger), aggregated.

Each round's network meshes the validation domains (seed + 1000); the round with the lowest
EP fraction - mean scaled Jacobian / 10 there is exported to ``policy/weights/net.npz`` (or
``--out``). Seeded and resumable: the rows, teacher meshes and weights of each round are kept
in the checkpoint directory.
"""
from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..policy.ranker import (
    CAND_DIM,
    STEP_DIM,
    RankRecording,
    default_path,
    load_ranker,
    save_ranker,
)
from .data import _parse, default_cache
from .train_cleanup import _domain, _pool_map


@dataclass
class Args:
    """Options of ``quadfront train net``."""

    out: str = ""
    """weights .npz to write (default: the package's policy/weights/net.npz)"""
    checkpoint: str = ""
    """checkpoint directory (default CACHE/net-SEED)"""
    resume: bool = True
    """continue from the checkpoint directory when it holds rounds"""
    seed: int = 1
    """seed of the domains and of the initialisation"""
    domains: int = 120
    """training domains"""
    val_domains: int = 24
    """validation domains (seed + 1000) that choose the exported round"""
    rounds: int = 1
    """rounds after the teacher's (expert iteration, or DAgger with --teacher rules)"""
    iter_domains: int = 40
    """training domains the expert iteration re-meshes each round (the first ones; the
    others keep the rules' meshes as their teacher)"""
    workers: int = 2
    """meshing processes"""
    width: int = 32
    """hidden width"""
    episodes: int = 3
    """meshes per domain and round of the expert iteration: the network's own and the rest
    search episodes (``quadfront.search``)"""
    epochs: int = 8
    """passes over the steps per fit"""
    lr: float = 3e-3
    """peak learning rate (AdamW, one cycle)"""
    batch: int = 512
    """steps per batch"""
    teacher: str = "final"
    """round 0's teacher: "final" (the front replayed over the rules' finished meshes, clean-up
    included: ``learn.net_replay``) or "rules" (the rules' own steps)"""
    mask_invalid: bool = False
    """leave the candidates the guard rejects out of the softmax"""
    threads: int = 1
    """torch CPU threads"""
    min_quads: int = 300
    """fewest quads a training domain aims at"""
    max_quads: int = 2500
    """most quads a training domain aims at"""


# ---------------------------------------------------------------- rows


def _mesh_task(task) -> dict:
    """Mesh one domain with the ranker (teacher: the rules' order), recording or not."""
    import quadfront as qf
    from ..quality import report

    seed, i, quads, weights, teacher, record = task[:6]
    keep = len(task) > 6 and task[6]
    episode = task[7] if len(task) > 7 else 0
    try:
        name, dom, size = _domain(seed, i, quads)
        if episode > 0:   # a search episode: the close calls taken either way by a coin
            import dataclasses

            from ..policy.ranker import seed_search
            from ..search import SEARCH_MARGIN

            weights = dataclasses.replace(load_ranker(weights), margin=SEARCH_MARGIN)
            seed_search(1000 * i + episode)
        rec = RankRecording(weights, teacher=teacher) if record else None
        if record:
            m = qf.mesh(dom, size, policy="net", weights=rec)
        else:   # the rules themselves, or the network ``weights``
            m = qf.mesh(dom, size, policy="rules" if teacher else "net",
                        **({} if teacher else {"weights": weights}))
    except Exception as exc:  # noqa: BLE001 - a domain that does not mesh is left out
        return {"ok": False, "error": str(exc)}
    r = report(m.points, m.quads)
    out = {"ok": True, "name": name, "ep": r["ep_frac"], "sj_mean": r["sj_mean"],
           "sj_worst": r["sj_worst"], "quads": len(m.quads),
           "fallbacks": m.info.get("fallbacks_total", 0),
           "next": m.info.get("fallbacks", {}).get("next_proposal", 0),
           "steps": sum(m.info.get("type_counts", {}).values()), "r_fin": r["r_fin"]}
    if keep:
        out.update(points=m.points, quads_array=m.quads, size=size)
    if record:
        out["S"], out["C"] = rec.steps()
    return out


def _replay_task(task) -> dict:
    """The rows of the front replayed over a finished mesh (points, quads, size)."""
    from .net_replay import replay_rows

    points, quads, size = task
    S, C, st = replay_rows(points, quads, size)
    return {"ok": True, "S": S, "C": C, "replay": st}


def _stack(recs: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    S, C, base = [], [], 0
    for r in recs:
        if not r.get("ok") or "S" not in r:
            continue
        s = r["S"].copy()
        s[:, 0] += base
        S.append(s)
        C.append(r["C"])
        base += len(r["C"])
    return (np.concatenate(S).astype(np.float32) if S else np.zeros((0, 3 + STEP_DIM), np.float32),
            np.concatenate(C).astype(np.float32) if C else np.zeros((0, CAND_DIM + 1), np.float32))


def _join(a: tuple, b: tuple) -> tuple:
    s2 = b[0].copy()
    s2[:, 0] += len(a[1])
    return np.concatenate([a[0], s2]), np.concatenate([a[1], b[1]])


# ---------------------------------------------------------------- fit


def fit(S: np.ndarray, C: np.ndarray, args: Args, seed: int) -> tuple[dict, dict]:
    """The ranker's arrays fit to the steps S (first candidate, count, label, step inputs)
    and candidates C; returns (layers, metrics)."""
    import torch
    from torch import nn

    torch.manual_seed(seed)
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(seed)
    n = len(S)
    first = S[:, 0].astype(np.int64)
    count = S[:, 1].astype(np.int64)
    label = S[:, 2].astype(np.int64)
    x = S[:, 3:]
    gv = C[:, CAND_DIM] > 0.5          # the guard takes the candidate
    C = C[:, :CAND_DIM]
    ok = (label >= 0) & (label < count)
    M = int(count.max())
    # padded (steps, M) candidate index, -1 beyond the count
    idx = first[:, None] + np.arange(M)[None, :]
    valid = np.arange(M)[None, :] < count[:, None]
    idx = np.where(valid, idx, 0)
    takes = valid & gv[idx]
    mu = np.concatenate([x.mean(0), C.mean(0)])
    sd = np.concatenate([x.std(0), C.std(0)])
    sd[sd < 1e-6] = 1.0
    xs = torch.from_numpy(((x - mu[:STEP_DIM]) / sd[:STEP_DIM]).astype(np.float32))
    cs = torch.from_numpy(((C - mu[STEP_DIM:]) / sd[STEP_DIM:]).astype(np.float32))
    H = args.width
    A = nn.Linear(STEP_DIM, H)
    B = nn.Linear(CAND_DIM, H, bias=False)
    W2 = nn.Linear(H, H)
    w3 = nn.Linear(H, 1)
    params = [*A.parameters(), *B.parameters(), *W2.parameters(), *w3.parameters()]
    keep = np.flatnonzero(ok & (takes.sum(1) >= 2))   # steps with a choice to make
    hold = keep[rng.random(len(keep)) < 0.1]
    train = np.setdiff1d(keep, hold)
    steps_per = max(1, (len(train) + args.batch - 1) // args.batch)
    opt = torch.optim.AdamW(params, lr=args.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr,
                                                total_steps=args.epochs * steps_per)
    idx_t = torch.from_numpy(idx)
    # the softmax runs over every candidate: the guard's rejects are negatives too, so
    # the network learns to rank what the guard takes first (``--mask-invalid``: only those)
    takes_t = torch.from_numpy(takes if args.mask_invalid else valid)
    label_t = torch.from_numpy(label)

    def logits(b):
        h0 = A(xs[b])                                   # (b, H)
        c = cs[idx_t[b]]                                # (b, M, CAND)
        h1 = torch.relu(h0[:, None, :] + B(c))
        z = w3(torch.relu(W2(h1)))[..., 0]
        return z.masked_fill(~takes_t[b], -1e9)

    loss_fn = nn.CrossEntropyLoss()
    for _epoch in range(args.epochs):
        perm = rng.permutation(train)
        for s in range(0, len(perm), args.batch):
            b = torch.from_numpy(perm[s:s + args.batch])
            loss = loss_fn(logits(b), label_t[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
    with torch.no_grad():
        def acc(rows):
            if len(rows) == 0:
                return float("nan")
            b = torch.from_numpy(rows)
            return float((logits(b).argmax(1) == label_t[b]).float().mean())
        metrics = {"steps": int(n), "labelled": int(len(keep)), "candidates": int(len(C)),
                   "train_acc": acc(train[:50000]), "held_acc": acc(hold),
                   "rules_top_share": float(np.mean(label[keep] == 0))}
    layers = {"A": A.weight.detach().double().numpy(), "B": B.weight.detach().double().numpy(),
              "b1": A.bias.detach().double().numpy(), "W2": W2.weight.detach().double().numpy(),
              "b2": W2.bias.detach().double().numpy(),
              "w3": w3.weight.detach().double().numpy()[0],
              "b3": w3.bias.detach().double().numpy(), "mu": mu.astype(np.float64),
              "sd": sd.astype(np.float64)}
    return layers, metrics


# ---------------------------------------------------------------- the run


def _summary(recs: list[dict]) -> dict:
    ok = [r for r in recs if r.get("ok")]
    if not ok:
        return {"meshed": 0}
    steps = max(1, sum(r["steps"] for r in ok))
    return {"meshed": len(ok), "failed": len(recs) - len(ok),
            "ep": float(np.mean([r["ep"] for r in ok])),
            "sj_mean": float(np.mean([r["sj_mean"] for r in ok])),
            "sj_worst": float(np.min([r["sj_worst"] for r in ok])),
            "next_share": sum(r["next"] for r in ok) / steps,
            "r_fin": float(np.mean([r["r_fin"] for r in ok if r.get("r_fin") is not None]))}


def _save_best(path: Path, best: dict[int, dict]) -> None:
    arrays = {}
    for i, b in best.items():
        arrays[f"p{i}"] = b["points"]
        arrays[f"q{i}"] = b["quads_array"]
        arrays[f"m{i}"] = np.array([b["size"], b["r_fin"], b["ep"]])
    np.savez_compressed(path, **arrays)


def _load_best(path: Path) -> dict[int, dict]:
    with np.load(path) as z:
        idx = sorted(int(k[1:]) for k in z.files if k.startswith("m"))
        return {i: {"points": z[f"p{i}"], "quads_array": z[f"q{i}"], "size": float(z[f"m{i}"][0]),
                    "r_fin": float(z[f"m{i}"][1]), "ep": float(z[f"m{i}"][2])} for i in idx}


def _score(s: dict) -> float:
    return s["ep"] - 0.1 * s["sj_mean"] if s.get("meshed") else float("inf")


def run(args: Args) -> Path:
    ck = Path(args.checkpoint) if args.checkpoint else default_cache() / f"net-{args.seed}"
    ck.mkdir(parents=True, exist_ok=True)
    quads = (args.min_quads, args.max_quads)
    log_path = ck / "log.json"
    log = json.loads(log_path.read_text()) if args.resume and log_path.is_file() else []
    t0 = time.perf_counter()
    rows = None
    val_tasks = [(args.seed + 1000, i, quads, None, True, False)
                 for i in range(args.val_domains)]
    if not log:
        base = _summary(_pool_map(_mesh_task, val_tasks, args.workers, "validation (rules)"))
        log.append({"round": -1, "val": base})
        log_path.write_text(json.dumps(log, indent=1))
    print(f"rules on validation: EP {log[0]['val']['ep']:.3%}, SJ mean "
          f"{log[0]['val']['sj_mean']:.4f}", file=sys.stderr)
    best_meshes: dict[int, dict] = {}
    for rnd in range(args.rounds + 1):
        wfile = ck / f"round{rnd}.npz"
        rfile = ck / f"rows{rnd}.npz"
        done = wfile.is_file() and rfile.is_file() and any(e["round"] == rnd for e in log)
        prev = None if rnd == 0 else str(ck / f"round{rnd - 1}.npz")
        if args.teacher == "final":
            # expert iteration: mesh with the last network (round 0: the rules), keep per
            # domain the best finished mesh so far by R_fin, replay those as the teacher
            if done and (ck / f"best{rnd}.npz").is_file():
                best_meshes = _load_best(ck / f"best{rnd}.npz")
            else:
                tasks = [(args.seed, i, quads, prev, rnd == 0, False, True, j)
                         for i in range(args.domains if rnd == 0
                                        else min(args.iter_domains, args.domains))
                         for j in range(1 if rnd == 0 else args.episodes)]
                recs = _pool_map(_mesh_task, tasks, args.workers,
                                 f"round {rnd}: meshes by {'the rules' if rnd == 0 else prev}")
                improved = set()
                for t, r in zip(tasks, recs):
                    i = t[1]
                    if r.get("ok") and r["r_fin"] is not None and (
                            i not in best_meshes or r["r_fin"] > best_meshes[i]["r_fin"]):
                        if i in best_meshes:
                            improved.add(i)
                        best_meshes[i] = {k: r[k] for k in ("points", "quads_array", "size",
                                                            "r_fin", "ep")}
                _save_best(ck / f"best{rnd}.npz", best_meshes)
                print(f"round {rnd}: {len(improved)} teacher meshes improved; teacher EP "
                      f"{np.mean([b['ep'] for b in best_meshes.values()]):.3%}, R_fin "
                      f"{np.mean([b['r_fin'] for b in best_meshes.values()]):.4f}",
                      file=sys.stderr)
        if done:
            with np.load(rfile) as z:
                new = (z["S"], z["C"])
            rows = new if rows is None or args.teacher == "final" else _join(rows, new)
            continue
        if args.teacher == "final":
            tasks = [(b["points"], b["quads_array"], b["size"]) for b in best_meshes.values()]
            recs = _pool_map(_replay_task, tasks, args.workers, f"round {rnd}: replays")
            new = _stack(recs)
            rows = new
        else:   # round 0 the rules' steps, later rounds the network's (DAgger), aggregated
            tasks = [(args.seed, i, quads, prev, rnd == 0, True) for i in range(args.domains)]
            recs = _pool_map(_mesh_task, tasks, args.workers,
                             f"round {rnd}: {'teacher' if rnd == 0 else 'network'} trajectories")
            new = _stack(recs)
            rows = new if rows is None else _join(rows, new)
        np.savez_compressed(rfile, S=new[0], C=new[1])
        layers, metrics = fit(rows[0], rows[1], args, args.seed + rnd)
        training = {"command": "quadfront train net " + _argv(args), "seed": args.seed,
                    "round": rnd, "domains": args.domains}
        save_ranker(wfile, layers, training, metrics)
        vt = [(s, i, q, str(wfile), False, False) for s, i, q, *_ in val_tasks]
        val = _summary(_pool_map(_mesh_task, vt, args.workers, f"round {rnd}: validation"))
        log.append({"round": rnd, "metrics": metrics, "val": val,
                    "time_s": time.perf_counter() - t0})
        log_path.write_text(json.dumps(log, indent=1))
        print(f"round {rnd}: held-out step accuracy {metrics['held_acc']:.3f}; validation EP "
              f"{val.get('ep', float('nan')):.3%}, SJ mean {val.get('sj_mean', 0):.4f}, "
              f"R_fin {val.get('r_fin', 0):.4f}, guard overrides "
              f"{val.get('next_share', 0):.2%} of steps ({time.perf_counter() - t0:.0f} s)",
              file=sys.stderr)
    best = min((e for e in log if e["round"] >= 0), key=lambda e: _score(e["val"]))
    src = load_ranker(ck / f"round{best['round']}.npz")
    out = Path(args.out) if args.out else default_path()
    header = src.header
    header["metrics"]["validation"] = best["val"]
    header["metrics"]["validation_rules"] = log[0]["val"]
    save_ranker(out, src.layers, header["training"], header["metrics"])
    print(f"wrote {out} (round {best['round']})", file=sys.stderr)
    return out


def _argv(args: Args) -> str:
    default = Args()
    return " ".join(f"--{k.replace('_', '-')} {v}" for k, v in asdict(args).items()
                    if v != getattr(default, k) and k not in ("out", "checkpoint", "resume"))


def main(argv=None) -> int:
    run(_parse(argv, Args, "quadfront train net", __doc__ or ""))
    return 0

