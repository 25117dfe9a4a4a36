"""Supervised training learns (torch): on rows replayed from jiggled grid meshes, every
network's training loss falls to under half, pi_a / pi_b beat the class prior (always answering
the most frequent class) and pi_c / pi_d beat predicting the mean on their training rows, and
on domains held out of training pi_b beats the class prior. (pi_a's held-out rows are ~99 % one
class on grids, too few rejects to tell a net from the prior; pi_c's targets vary too little.)

Runs in CI: the test extra installs the pinned CPU torch."""
from __future__ import annotations

import copy

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("tqdm")

from quadfront.learn import train_sl  # noqa: E402
from quadfront.learn.nets import NetConfig, PolicyNet, focal_loss  # noqa: E402
from quadfront.learn.replay import replay_region, save_dataset  # noqa: E402

NETS = "abcd"


def grid_mesh(nx: int, ny: int, h: float):
    """A structured nx x ny grid of h-squares: points, CCW quads, boundary loop, flags."""
    ij = [(i, j) for j in range(ny + 1) for i in range(nx + 1)]
    pts = np.array([(i * h, j * h) for i, j in ij], float)
    vid = {p: k for k, p in enumerate(ij)}
    quads = np.array([(vid[i, j], vid[i + 1, j], vid[i + 1, j + 1], vid[i, j + 1])
                      for j in range(ny) for i in range(nx)], np.int64)
    ring = ([(i, 0) for i in range(nx)] + [(nx, j) for j in range(ny)]
            + [(i, ny) for i in range(nx, 0, -1)] + [(0, j) for j in range(ny, 0, -1)])
    loop = np.array([vid[p] for p in ring], np.int64)
    boundary = np.zeros(len(pts), np.int64)
    boundary[loop] = 1
    return pts, quads, loop, boundary


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """Tiny batches: one torch thread is fastest, and fair to the other tests' cores."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def rows():
    """Replayed rows of 54 grids (2..7 x 2..7 cells, three cell sizes, each sheared, stretched
    and turned at random: parallelogram cells whose new vertices the local angles and edge
    lengths predict), domain id per row."""
    rng = np.random.default_rng(0)
    parts = []
    for nx in range(2, 8):
        for ny in range(2, 8, 1):
            if (nx + ny) % 2:
                continue
            for h in (1.0, 0.1, 3.0):
                pts, quads, loop, boundary = grid_mesh(nx, ny, h)
                shear, stretch, turn = rng.uniform(-0.5, 0.5), rng.uniform(0.6, 1.6), \
                    rng.uniform(0, 2 * np.pi)
                c, s = np.cos(turn), np.sin(turn)
                pts = pts @ (np.array([[c, -s], [s, c]])
                             @ np.array([[1.0, shear], [0.0, stretch]])).T
                parts.append(replay_region(pts, quads, [loop], boundary,
                                           np.full(len(pts), h), h)[0])
    out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    for k in NETS:
        out[f"dom_{k}"] = np.concatenate(
            [np.full(len(p[f"x_{k}"]), i, np.int32) for i, p in enumerate(parts)])
    # pi_d gets no rows from grids: borrow pi_c's states with pi_c's targets twice over
    out["x_d"], out["y_d"], out["dom_d"] = out["x_c"], np.tile(out["y_c"], 2), out["dom_c"]
    return out


def _loss(model, name: str, x: np.ndarray, y: np.ndarray, alpha) -> float:
    with torch.no_grad():
        out = model(torch.from_numpy(x.astype(np.float32)))
        if name in "ab":
            return float(focal_loss(out, torch.from_numpy(y.astype(np.int64)), alpha, 2.0))
        return float(((out - torch.from_numpy(y.astype(np.float32))) ** 2).sum(1).mean())


@pytest.mark.parametrize("name", NETS)
def test_the_training_loss_falls(rows, name: str) -> None:
    x, y = rows[f"x_{name}"], rows[f"y_{name}"]
    assert len(x) >= 50
    torch.manual_seed(0)
    model = PolicyNet(NetConfig(name=name, width=16, blocks=1))
    xt = torch.from_numpy(x.astype(np.float32))
    model.in_mean.copy_(xt.mean(0))
    model.in_std.copy_(xt.std(0).clamp_min(1e-3))
    model.eval()
    alpha = None
    if name in "ab":
        alpha = torch.from_numpy(train_sl.class_weights(y, model.cfg.out_dim)).float()
    before = _loss(model, name, x, y, alpha)
    args = train_sl.Args(epochs=40, width=16, blocks=1, batch=64, lr=5e-3, seed=0,
                         input_noise=0.0)
    trained = train_sl.train_net(name, x, y, args, init=copy.deepcopy(model), progress=False)
    after = _loss(trained, name, x, y, alpha)
    assert after < 0.5 * before, (before, after)
    with torch.no_grad():
        pred = trained(torch.from_numpy(x.astype(np.float32))).numpy()
    if name in "ab":
        prior = np.bincount(y).max() / len(y)                 # always the most frequent class
        assert (pred.argmax(1) == y).mean() > prior, ((pred.argmax(1) == y).mean(), prior)
    else:
        mean_mse = float(((y - y.mean(0)) ** 2).sum(1).mean())   # always the mean
        assert after < mean_mse, (after, mean_mse)


def test_held_out_accuracy_beats_the_class_prior(rows, tmp_path) -> None:
    """The whole `train sl` run (split by domain, train, prior correction, export): pi_b's
    accuracy on the held-out domains beats answering its most frequent class."""
    data = tmp_path / "d.npz"
    save_dataset(data, rows, {})
    args = train_sl.Args(data=str(data), out=str(tmp_path / "w.npz"),
                         checkpoints=str(tmp_path / "ck"), epochs=40, width=16, blocks=1,
                         batch=64, lr=5e-3, holdout=0.3, seed=0, threads=1, input_noise=0.0)
    metrics = train_sl.run(args)
    held = train_sl.split_domains(rows["dom_b"], args.holdout, args.seed)
    y = rows["y_b"][held]
    assert len(y) >= 100 and len(np.unique(y)) == 3
    prior = np.bincount(y).max() / len(y)                  # always the most frequent class
    assert metrics["b"]["accuracy"] > prior, (metrics["b"], prior)
    assert metrics["a"]["n"] > 0 and metrics["c"]["n"] > 0 and metrics["d"]["n"] > 0
    from quadfront.policy.net import load_weights

    assert load_weights(tmp_path / "w.npz").header["nets"]["b"]["width"] == 16
