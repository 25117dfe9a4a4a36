"""Dataset extraction (replay of teacher meshes), training domains and a training smoke run."""
from __future__ import annotations

import math

import numpy as np
import pytest

from quadfront.learn.replay import load_dataset, replay_region, save_dataset


def grid_mesh(n: int, h: float = 1.0):
    """A structured n x n grid of the square [0, n h]^2: points, CCW quads, boundary loop, flags."""
    ij = [(i, j) for j in range(n + 1) for i in range(n + 1)]
    pts = np.array([(i * h, j * h) for i, j in ij], float)
    vid = {p: k for k, p in enumerate(ij)}
    quads = np.array([(vid[i, j], vid[i + 1, j], vid[i + 1, j + 1], vid[i, j + 1])
                      for j in range(n) for i in range(n)], np.int64)
    ring = ([(i, 0) for i in range(n)] + [(n, j) for j in range(n)]
            + [(i, n) for i in range(n, 0, -1)] + [(0, j) for j in range(n, 0, -1)])
    loop = np.array([vid[p] for p in ring], np.int64)
    boundary = np.zeros(len(pts), np.int64)
    boundary[loop] = 1
    return pts, quads, loop, boundary


def replay_grid(n, h=1.0):
    pts, quads, loop, boundary = grid_mesh(n, h)
    size = np.full(len(pts), h)
    return replay_region(pts, quads, [loop], boundary, size, h)


def test_replay_2x2_grid_known_rows():
    rows, st = replay_grid(2)
    assert st == {"quads": 4, "replayed": 4, "stuck": False, "rejected": 1}
    # the first candidate is a corner (90 degrees): type 1 with the centre as the new vertex
    assert rows["y_a"][0] == 1 and rows["y_b"][0] == 0
    af, rf = rows["y_c"][0]
    assert af == pytest.approx(0.5, abs=1e-6)
    assert rf == pytest.approx(math.sqrt(2) / 6, abs=1e-6)   # |P0 X| over the six front edges
    # state of that corner: P1r = (1, 0) by construction, P1l at 90 degrees
    x = rows["x_a"][0]
    assert x[0:2] == pytest.approx([1, 0]) and x[8:10] == pytest.approx([0, 1])
    assert list(x[22:27]) == [-0.5] * 5                  # all boundary vertices, no quads yet
    # then the 90-degree corner whose teacher quad needs the new centre vertex (on the front,
    # not a neighbour: a split) is rejected; a type 3 and a type 2 follow (P2r / P2l of the
    # centre), and the last loop of four edges is closed (no row)
    assert rows["y_a"].tolist() == [1, 0, 1, 1]
    assert rows["y_b"].tolist() == [0, 2, 1]
    assert rows["x_d"].shape == (0, 28)


def test_replay_3x3_grid_scale_invariant():
    a, st = replay_grid(3)
    b, _ = replay_grid(3, h=0.01)
    assert st["replayed"] == 9 and not st["stuck"]
    assert a["y_b"].tolist().count(0) >= 2
    for k in ("x_a", "y_b", "y_c"):
        np.testing.assert_allclose(a[k], b[k], atol=1e-5)
    # the first step cuts a corner: type 1 at angle fraction 1/2
    assert a["y_b"][0] == 0 and a["y_c"][0, 0] == pytest.approx(0.5, abs=1e-6)


def test_dataset_roundtrip(tmp_path):
    rows, _ = replay_grid(3)
    dom = {f"dom_{k}": np.zeros(len(rows[f"x_{k}"]), np.int32) for k in "abcd"}
    save_dataset(tmp_path / "d.npz", {**rows, **dom}, {"note": "test"})
    back, header = load_dataset(tmp_path / "d.npz")
    assert header["summary"] == {"note": "test"}
    for k, v in rows.items():
        np.testing.assert_array_equal(back[k], v)


def test_dataset_schema_refused(tmp_path):
    np.savez(tmp_path / "bad.npz", header=np.str_('{"schema": "other", "version": 9}'))
    with pytest.raises(ValueError, match="remake it"):
        load_dataset(tmp_path / "bad.npz")


def test_paper_polygon_simple_and_seeded():
    from shapely.geometry import Polygon

    from quadfront.shapes import paper_polygon

    for n in (4, 10, 30):
        p = paper_polygon(np.random.default_rng(n), n)
        assert p.shape == (n, 2) and (p >= 0).all() and (p <= 1).all()
        assert Polygon(p).is_valid
        np.testing.assert_array_equal(p, paper_polygon(np.random.default_rng(n), n))


@pytest.mark.parametrize("family", ["paper", "blob", "holes", "ortho", "exterior", "shared"])
def test_domain_families(family):
    from quadfront.learn.data import make_domain

    dom, size = make_domain(family, 123, 0)
    assert size > 0 and dom.area > 0
    if family == "shared":
        assert len(dom.regions) >= 2
    if family in ("holes", "exterior"):
        assert any(r.holes for r in dom.regions)


def test_training_smoke(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("tqdm")
    from quadfront.learn import train_sl
    from quadfront.policy.net import load_weights

    parts = [replay_grid(n)[0] for n in (2, 3, 4, 5)]
    rows = {}
    for k in parts[0]:
        rows[k] = np.concatenate([p[k] for p in parts])
    for k in "abcd":
        rows[f"dom_{k}"] = np.concatenate(
            [np.full(len(p[f"x_{k}"]), i, np.int32) for i, p in enumerate(parts)])
    # pi_d needs rows: borrow pi_c's states with made-up targets
    rows["x_d"], rows["y_d"], rows["dom_d"] = rows["x_c"], np.tile(rows["y_c"], 2), rows["dom_c"]
    save_dataset(tmp_path / "d.npz", rows, {})
    out = tmp_path / "w.npz"
    metrics = train_sl.main(["--data", str(tmp_path / "d.npz"), "--out", str(out), "--epochs", "1",
                             "--width", "8", "--blocks", "1", "--holdout", "0.25",
                             "--checkpoints", str(tmp_path / "ck")])
    assert metrics == 0
    w = load_weights(out)
    assert w.header["nets"]["b"]["width"] == 8
    assert (tmp_path / "ck" / "sl-pi_a.pt").exists()


def test_prior_correction_undoes_the_class_weights_shift():
    pytest.importorskip("torch")
    from quadfront.learn.train_sl import class_weights, prior_corrected

    y = np.array([0] * 90 + [1] * 6 + [2] * 4)
    alpha = class_weights(y, 4)
    freq = np.bincount(y, minlength=4) / len(y)
    assert np.isclose((alpha * freq).sum(), 1.0)           # mean weight 1 over the rows
    assert alpha[2] > alpha[1] > alpha[0]                  # rarer classes weigh more
    w = np.zeros((4, 3))
    b = np.log(alpha)                                      # logits biased exactly by log(alpha)
    (w2, b2), = prior_corrected([(w, b)], alpha)
    assert np.allclose(b2, 0.0) and w2 is w


def test_input_noise_changes_training_and_is_seeded():
    """--input-noise perturbs the states each batch (same seed: same weights; none: others)."""
    torch = pytest.importorskip("torch")
    from quadfront.learn.train_sl import Args, train_net

    rows = replay_grid(4)[0]
    x, y = rows["x_b"], rows["y_b"]

    def weights(noise: float):
        args = Args(epochs=2, width=8, blocks=1, input_noise=noise, seed=3)
        torch.manual_seed(3)                      # the initial weights
        model = train_net("b", x, y, args, progress=False)
        return np.concatenate([p.detach().numpy().ravel() for p in model.parameters()])

    a, b, c = weights(0.3), weights(0.3), weights(0.0)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
