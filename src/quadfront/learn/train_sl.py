"""Supervised training of the four policy networks (paper §3.2), in one script.

    quadfront train sl [--data DATASET.npz] [--epochs 12] [--width 64] [--blocks 4] ...
    quadfront train sl --eval-only [--weights sl.npz]      # held-out metrics of a weights file

Reads the dataset of ``quadfront train data`` (replayed teacher meshes), holds
out a fraction of the *domains* (not rows) for evaluation, trains pi_a and
pi_b with focal loss and pi_c and pi_d with MSE (paper eqs. 9-11), saves a
checkpoint per network (``state_dict`` + config, never a pickled module),
exports the versioned ``.npz`` that ``policy/net.py`` runs without torch and
prints the held-out evaluation next to the paper's Table 1.
"""
from __future__ import annotations

import json
import random
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from numba import njit

from ..policy import net as policy_net
from .data import DATA_VERSION, _parse, default_cache
from .nets import NetConfig, PolicyNet, focal_loss
from .replay import NETS, load_dataset

#: paper Table 1 (held-out): pi_a / pi_b accuracy, pi_c / pi_d MSE
PAPER_TABLE1 = {"a": 0.9978, "b": 0.9807, "c": 0.0017, "d": 0.0037}


@dataclass
class Args:
    """Options of ``quadfront train sl``."""

    data: str = ""
    """dataset .npz (default: the newest CACHE/sl-dataset-v*.npz)"""
    out: str = ""
    """weights .npz to write (default: the package's policy/weights/sl.npz)"""
    checkpoints: str = ""
    """checkpoint directory (default CACHE/checkpoints)"""
    seed: int = 0
    """seed of the split, the initialisation and the batch order"""
    width: int = 64
    """hidden width of every network"""
    blocks: int = 4
    """residual blocks per network (the paper uses 10)"""
    epochs: int = 12
    """passes over the training rows per network"""
    batch: int = 512
    """rows per step"""
    lr: float = 2e-3
    """peak learning rate (AdamW, cosine decay)"""
    weight_decay: float = 1e-4
    """AdamW weight decay"""
    gamma: float = 2.0
    """focal loss focusing parameter"""
    holdout: float = 0.1
    """fraction of domains held out for evaluation"""
    threads: int = 2
    """torch CPU threads"""
    max_rows: int = 0
    """use at most this many training rows per network (0: all; for smoke runs)"""
    nets: str = "abcd"
    """which networks to train"""
    eval_only: bool = False
    """evaluate --weights on the held-out split instead of training"""
    weights: str = ""
    """weights file for --eval-only (default: the shipped sl.npz)"""
    prior_correction: bool = True
    """export pi_a / pi_b logits minus log(alpha) (alpha: the focal loss's class weights), so
    the engine's most-probable-first order follows the data's frequencies, not the weights'"""
    input_noise: float = 0.3
    """training-time Gaussian noise on the state inputs, in units of each input's std (the
    labels stay the teacher's): the policy also learns the teacher's action for states a
    little off the teacher's path, where its own mistakes take it"""


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def _default_data() -> Path:
    found = sorted((default_cache()).glob(f"sl-dataset-v{DATA_VERSION}-*.npz"),
                   key=lambda p: p.stat().st_mtime)
    if not found:
        raise SystemExit("no dataset found: run `quadfront train data` first (or pass --data)")
    return found[-1]


def split_domains(dom: np.ndarray, holdout: float, seed: int) -> np.ndarray:
    """Boolean mask of held-out rows: whole domains, drawn with ``seed``."""
    ids = np.unique(dom)
    rng = np.random.default_rng(seed)
    k = max(1, int(round(holdout * len(ids)))) if len(ids) > 1 else 0
    held = rng.choice(ids, size=k, replace=False) if k else np.empty(0, ids.dtype)
    return np.isin(dom, held)


def evaluate(name: str, pred: np.ndarray, y: np.ndarray) -> dict:
    """Held-out metric: accuracy for pi_a / pi_b, paper MSE (summed over coordinates) for c / d."""
    if len(y) == 0:
        return {"n": 0}
    if name in ("a", "b"):
        cls = pred.argmax(1)
        out = {"n": int(len(y)), "accuracy": float((cls == y).mean())}
        if name == "a":
            out["accept_recall"] = float((cls[y == 1] == 1).mean()) if (y == 1).any() else None
            out["reject_recall"] = float((cls[y == 0] == 0).mean()) if (y == 0).any() else None
        return out
    return {"n": int(len(y)), "mse": float(((pred - y) ** 2).sum(1).mean())}


def class_weights(y: np.ndarray, n: int) -> np.ndarray:
    """Focal-loss class weights alpha_c ~ 1 / sqrt(freq_c), mean weight 1 over the rows."""
    freq = np.bincount(np.asarray(y, np.int64), minlength=n) / max(len(y), 1)
    alpha = 1.0 / np.sqrt(np.maximum(freq, 1e-4))
    return alpha / (alpha * freq).sum()


def prior_corrected(layers: list, alpha: np.ndarray) -> list:
    """The head's logits minus log(alpha): undoes the shift the class weights put into the
    logits, so the exported probabilities (and their argmax) are calibrated to the data."""
    w, b = layers[-1]
    return [*layers[:-1], (w, b - np.log(alpha))]


def train_net(name: str, x: np.ndarray, y: np.ndarray, args: Args, log=print,
              init: PolicyNet | None = None, progress: bool = True,
              weighted: bool = True, alpha: np.ndarray | None = None) -> PolicyNet:
    """Train one network on rows (x, y); returns the model (eval mode).

    ``init`` fine-tunes that model (RL) instead of a fresh one (SL); ``args`` gives
    epochs, batch, lr, weight decay, gamma and seed either way. ``weighted``: the focal
    loss of pi_a / pi_b uses ``class_weights`` of ``y`` (else alpha = 1), or ``alpha`` if given.
    """
    from quadfront.progress import bar as progress_bar

    xt = torch.from_numpy(x.astype(np.float32))
    classify = name in ("a", "b")
    yt = torch.from_numpy(y.astype(np.int64) if classify else y.astype(np.float32))
    if init is None:
        cfg = NetConfig(name=name, width=args.width, blocks=args.blocks)
        model = PolicyNet(cfg)
        model.in_mean.copy_(xt.mean(0))
        model.in_std.copy_(xt.std(0).clamp_min(1e-3))
    else:
        model = init
        cfg = model.cfg
    if classify:
        if alpha is None:
            alpha = class_weights(y, cfg.out_dim) if weighted else np.ones(cfg.out_dim)
        alpha = torch.from_numpy(np.asarray(alpha, np.float64)).float()
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    steps = args.epochs * max(1, (len(xt) + args.batch - 1) // args.batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=steps,
                                                pct_start=0.1)
    gen = torch.Generator().manual_seed(args.seed + ord(name))
    bar = progress_bar(range(args.epochs), desc=f"pi_{name}", unit="epoch",
                       asked=None if progress else False)
    for _epoch in bar:
        model.train()
        perm = torch.randperm(len(xt), generator=gen)
        tot, cnt = 0.0, 0
        for i in range(0, len(xt), args.batch):
            idx = perm[i:i + args.batch]
            xb = xt[idx]
            if args.input_noise > 0.0:
                xb = xb + args.input_noise * model.in_std * torch.randn(xb.shape, generator=gen)
            out = model(xb)
            if classify:
                loss = focal_loss(out, yt[idx], alpha, args.gamma)
            else:
                loss = ((out - yt[idx]) ** 2).sum(1).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            tot += float(loss.detach()) * len(idx)
            cnt += len(idx)
        bar.set_postfix(loss=f"{tot / max(cnt, 1):.5f}")
    model.eval()
    return model


def _predict_torch(model: PolicyNet, x: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        return model(torch.from_numpy(x.astype(np.float32))).double().numpy()


def forward_time_us(w: policy_net.PolicyWeights, name: str, reps: int = 20000) -> float:
    """Mean wall time of one numba ``mlp_forward`` call (microseconds)."""
    params, table = w.params[name], w.table[name]
    x = np.random.default_rng(0).normal(size=table[0, 2])
    out = np.empty(table[-1, 1])
    h = np.empty(w.width)
    u = np.empty(w.width)
    _time_loop(x, params, table, out, h, u, 10)
    t0 = time.perf_counter()
    _time_loop(x, params, table, out, h, u, reps)
    return 1e6 * (time.perf_counter() - t0) / reps


@njit(cache=False)
def _time_loop(x, params, table, out, h, u, reps):
    s = 0.0
    for _ in range(reps):
        x[0] += 1e-9  # defeat hoisting
        policy_net.mlp_forward(x, params, table, out, h, u)
        s += out[0]
    return s


def _print_table(metrics: dict) -> None:
    print("held-out evaluation (domains never seen in training)      paper Table 1")
    for k in NETS:
        m = metrics.get(k, {})
        if not m or not m.get("n"):
            continue
        if k in ("a", "b"):
            print(f"  pi_{k}  accuracy {100 * m['accuracy']:6.2f}%   ({m['n']:7d} rows)"
                  f"        {100 * PAPER_TABLE1[k]:.2f}%")
        else:
            print(f"  pi_{k}  MSE      {m['mse']:8.5f}  ({m['n']:7d} rows)        "
                  f"{PAPER_TABLE1[k]:.4f}")


def run(args: Args) -> dict:
    """Train (or evaluate) and export; returns the held-out metrics by network."""
    _seed_everything(args.seed)
    torch.set_num_threads(args.threads)
    data_path = Path(args.data) if args.data else _default_data()
    rows, header = load_dataset(data_path)
    print(f"dataset {data_path}: " + ", ".join(f"pi_{k} {len(rows[f'x_{k}'])} rows" for k in NETS))
    metrics: dict[str, dict] = {}
    if args.eval_only:
        w = policy_net.load_weights(args.weights or None)
        for k in NETS:
            held = split_domains(rows[f"dom_{k}"], args.holdout, args.seed)
            x, y = rows[f"x_{k}"][held], rows[f"y_{k}"][held]
            metrics[k] = evaluate(k, w.predict(k, x) if len(x) else np.zeros((0, 1)), y)
        _print_table(metrics)
        return metrics
    ckpt = Path(args.checkpoints) if args.checkpoints else default_cache() / "checkpoints"
    ckpt.mkdir(parents=True, exist_ok=True)
    layers, times = {}, {}
    for k in NETS:
        x, y, dom = rows[f"x_{k}"], rows[f"y_{k}"], rows[f"dom_{k}"]
        held = split_domains(dom, args.holdout, args.seed)
        xtr, ytr = x[~held], y[~held]
        if args.max_rows and len(xtr) > args.max_rows:
            pick = np.random.default_rng(args.seed).choice(len(xtr), args.max_rows, replace=False)
            xtr, ytr = xtr[pick], ytr[pick]
        ck = ckpt / f"sl-pi_{k}.pt"
        t0 = time.perf_counter()
        if k in args.nets or not ck.exists():
            model = train_net(k, xtr, ytr, args)
            torch.save({"state_dict": model.state_dict(), "config": model.cfg.to_dict(),
                        "args": asdict(args)}, ck)
        else:  # reuse our own checkpoint (weights_only: nothing in it can run code)
            state = torch.load(ck, weights_only=True)
            model = PolicyNet(NetConfig(**state["config"]))
            model.load_state_dict(state["state_dict"])
            model.eval()
        times[k] = time.perf_counter() - t0
        metrics[k] = evaluate(k, _predict_torch(model, x[held]), y[held])
        metrics[k]["train_rows"] = int(len(xtr))
        metrics[k]["train_time_s"] = times[k]
        layers[k] = [(w.numpy(), b.numpy()) for w, b in model.layers()]
        if k in ("a", "b") and args.prior_correction:
            layers[k] = prior_corrected(layers[k], class_weights(ytr, model.cfg.out_dim))
            metrics[k] = evaluate(k, policy_net.forward_numpy(x[held].astype(np.float64),
                                                             *policy_net.pack_layers(layers[k])),
                                  y[held])
            metrics[k]["train_rows"] = len(xtr)
            metrics[k]["train_time_s"] = times[k]
    out = Path(args.out) if args.out else policy_net.default_path("sl")
    training = {"dataset": data_path.name, "dataset_summary": header.get("summary", {}),
                "args": asdict(args), "torch": torch.__version__}
    policy_net.save_weights(out, layers, training=training, metrics=metrics)
    w = policy_net.load_weights(out)
    for k in NETS:
        metrics[k]["forward_us"] = forward_time_us(w, k)
    policy_net.save_weights(out, layers, training=training, metrics=metrics)
    _print_table(metrics)
    print("numba forward pass: " + ", ".join(f"pi_{k} {metrics[k]['forward_us']:.2f} us"
                                            for k in NETS))
    print(f"weights: {out} ({out.stat().st_size / 1e3:.0f} kB); checkpoints in {ckpt}")
    print(json.dumps({k: {m: v for m, v in d.items()} for k, d in metrics.items()}))
    return metrics


def main(argv: Sequence[str] | None = None) -> int:
    """``quadfront train sl``."""
    run(_parse(argv, Args, "quadfront train sl", __doc__ or ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
