"""Torch-free inference of the learned policies: weights file, numpy / numba forward passes."""
from __future__ import annotations

import json

import numpy as np
import pytest

from quadfront.errors import WeightsError
from quadfront.policy import net
from quadfront.policy.state import STATE_DIM


def random_layers(rng, width=16, blocks=2):
    layers = {}
    for k, out in net.OUT_DIM.items():
        dims = [(width, STATE_DIM)] + [(width, width)] * (2 * blocks) + [(out, width)]
        layers[k] = [(rng.normal(size=d) / np.sqrt(d[1]), rng.normal(size=d[0])) for d in dims]
    return layers


@pytest.fixture
def weights_file(tmp_path):
    path = tmp_path / "w.npz"
    net.save_weights(path, random_layers(np.random.default_rng(0)), training={"rows": 3},
                     metrics={"a": {"accuracy": 0.5}})
    return path


def test_roundtrip_and_header(weights_file):
    w = net.load_weights(weights_file)
    assert w.header["schema"] == net.WEIGHTS_SCHEMA and w.header["state_dim"] == STATE_DIM
    assert w.header["nets"]["a"] == {"width": 16, "blocks": 2, "out_dim": 2, "in_dim": STATE_DIM}
    assert w.header["training"] == {"rows": 3} and w.width == 16
    layers = random_layers(np.random.default_rng(0))
    x = np.random.default_rng(1).normal(size=STATE_DIM)
    for k in net.NET_NAMES:
        h = x
        for i, (W, b) in enumerate(layers[k]):   # the documented forward pass, spelled out
            if i == 0:
                h = np.maximum(W @ h + b, 0)
            elif i == len(layers[k]) - 1:
                h = W @ h + b
            elif i % 2 == 1:
                u = np.maximum(W @ h + b, 0)
            else:
                h = np.maximum(h + W @ u + b, 0)
        np.testing.assert_allclose(w.predict(k, x), h, rtol=1e-12, atol=1e-12)


def test_numba_equals_numpy(weights_file):
    w = net.load_weights(weights_file)
    xs = np.random.default_rng(2).normal(size=(20, STATE_DIM))
    h, u = np.empty(w.width), np.empty(w.width)
    for k in net.NET_NAMES:
        ref = net.forward_numpy(xs, w.params[k], w.table[k])
        out = np.empty(net.OUT_DIM[k])
        for i, x in enumerate(xs):
            net.mlp_forward(x, w.params[k], w.table[k], out, h, u)
            np.testing.assert_allclose(out, ref[i], rtol=1e-10, atol=1e-12)
    z = np.array([1.0, 2.0, 3.0])
    net.softmax_inplace(z)
    np.testing.assert_allclose(z, np.exp([1, 2, 3]) / np.exp([1, 2, 3]).sum())


def _rewrite(src, dst, **changes):
    with np.load(src, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    header = json.loads(str(data["header"]))
    header.update(changes)
    data["header"] = np.str_(json.dumps(header))
    np.savez(dst, **data)


def test_other_schema_refused(weights_file, tmp_path):
    _rewrite(weights_file, tmp_path / "v.npz", version=net.WEIGHTS_VERSION + 1)
    with pytest.raises(WeightsError, match="retrain"):
        net.load_weights(tmp_path / "v.npz")
    _rewrite(weights_file, tmp_path / "s.npz", state_dim=STATE_DIM + 1)
    with pytest.raises(WeightsError, match="inputs"):
        net.load_weights(tmp_path / "s.npz")
    np.savez(tmp_path / "n.npz", a=np.zeros(3))
    with pytest.raises(WeightsError, match="no header"):
        net.load_weights(tmp_path / "n.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(WeightsError, match="unreadable"):
        net.load_weights(tmp_path / "junk.npz")
    with pytest.raises(WeightsError, match="not found"):
        net.load_weights(tmp_path / "missing.npz")


def test_malformed_table_refused(weights_file, tmp_path):
    with np.load(weights_file, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    data["b_params"] = data["b_params"][:-1]
    np.savez(tmp_path / "m.npz", **data)
    with pytest.raises(WeightsError, match="pi_b is malformed"):
        net.load_weights(tmp_path / "m.npz")


def test_shipped_weights_load():
    if not net.default_path("sl").exists():
        pytest.skip("no shipped sl.npz yet")
    w = net.load_weights()
    assert set(w.header["metrics"]) == set(net.NET_NAMES)
    assert w.header["nets"]["a"]["width"] <= 64


def test_numpy_and_numba_equal_torch():
    torch = pytest.importorskip("torch")
    from quadfront.learn.nets import NetConfig, PolicyNet

    torch.manual_seed(0)
    xs = np.random.default_rng(3).normal(size=(32, STATE_DIM))
    for k in net.NET_NAMES:
        model = PolicyNet(NetConfig(name=k, width=24, blocks=3)).double().eval()
        model.in_mean.copy_(torch.randn(STATE_DIM, dtype=torch.float64))
        model.in_std.copy_(torch.rand(STATE_DIM, dtype=torch.float64) + 0.5)
        with torch.no_grad():
            ref = model(torch.from_numpy(xs)).numpy()
        params, table = net.pack_layers([(w.numpy(), b.numpy()) for w, b in model.layers()])
        np.testing.assert_allclose(net.forward_numpy(xs, params, table), ref, rtol=1e-9, atol=1e-10)
        out, h, u = np.empty(ref.shape[1]), np.empty(24), np.empty(24)
        for i in range(len(xs)):
            net.mlp_forward(xs[i], params, table, out, h, u)
            np.testing.assert_allclose(out, ref[i], rtol=1e-9, atol=1e-10)


def test_layers_round_trip_through_save(tmp_path):
    from quadfront.policy.net import load_weights, save_weights

    w = load_weights(policy="sl")
    out = save_weights(tmp_path / "copy.npz", w.layers(), policy="sl")
    w2 = load_weights(out)
    for k in w.params:
        assert np.array_equal(w.params[k], w2.params[k])
        assert np.array_equal(w.table[k], w2.table[k])
