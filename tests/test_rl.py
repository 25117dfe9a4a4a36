"""RL fine-tuning (learn/train_rl.py): exploration noise, the top-K store, a tiny run."""
from __future__ import annotations

import numpy as np
import pytest

import quadfront as qf
from quadfront.learn.data import family_of, make_domain
from quadfront.learn.rl_rows import Store
from quadfront.learn.train_rl import episode
from quadfront.policy.net import default_path, load_weights
from quadfront.policy.learned import Recording, seed_noise

NOISE = (0.99, 0.05, 1e-4)


def _domain():
    return make_domain("holes", 3, 1)


def test_noise_off_is_the_shipped_policy():
    dom, size = _domain()
    w = load_weights(policy="sl")
    a = qf.mesh(dom, size, policy="sl")
    b = qf.mesh(dom, size, policy="sl", weights=w.arrays(None))
    assert a.validate() == [] and b.validate() == []
    assert np.array_equal(a.quads, b.quads) and np.allclose(a.points, b.points)


def test_noise_is_seeded_and_explores():
    dom, size = _domain()
    w = load_weights(policy="sl")
    base = qf.mesh(dom, size, policy="sl")
    runs = []
    for s in (11, 11, 12, 13, 14):
        seed_noise(s)
        m = qf.mesh(dom, size, policy="sl", weights=w.arrays(NOISE))
        assert m.validate() == []
        runs.append(m)
    assert np.array_equal(runs[0].quads, runs[1].quads)          # same seed, same mesh
    assert np.allclose(runs[0].points, runs[1].points)
    assert any(len(m.quads) != len(base.quads) or not np.allclose(m.points[:len(base.points)],
               base.points[:len(m.points)]) for m in runs[2:])  # the noise changes the mesh


def test_episode_scores_a_valid_mesh_and_returns_its_arrays():
    spec = (family_of(1, 0), 1, 0)
    rec = episode((str(default_path("sl")), 0, spec, 5, NOISE))
    assert rec["valid"] and rec["r_fin"] > 0 and 0 <= rec["ep_frac"] < 1
    m = rec["mesh"]
    assert m["quads"].shape[1] == 4 and m["n_seeds"] > 0
    assert qf.quality_report(m["points"], m["quads"])["r_fin"] == pytest.approx(rec["r_fin"])


def test_store_keeps_top_k_of_meshes_beating_the_best():
    s = Store(2)
    s.best[0] = 0.5                               # the SL mesh's R_fin
    assert not s.offer({"dom": 0, "valid": True, "r_fin": 0.4})
    assert not s.offer({"dom": 0, "valid": False, "r_fin": 0.9})
    assert s.offer({"dom": 0, "valid": True, "r_fin": 0.6})
    assert not s.offer({"dom": 0, "valid": True, "r_fin": 0.55})   # not above the best so far
    assert s.offer({"dom": 0, "valid": True, "r_fin": 0.7})
    assert s.offer({"dom": 0, "valid": True, "r_fin": 0.8})
    assert [e["r_fin"] for e in s.all()] == [0.8, 0.7]
    assert s.best[0] == 0.8


def test_tiny_rl_run_writes_weights_plot_and_resumes(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("tqdm")
    from quadfront.learn.train_rl import Args, run

    args = Args(domains=2, val_domains=1, rounds=1, episodes=2, workers=1, epochs=1,
                checkpoint=str(tmp_path / "ck"), out=str(tmp_path / "rl.npz"))
    state = run(args)
    assert state["round"] == 1 and len(state["history"]) == 2
    w = load_weights(tmp_path / "rl.npz")
    assert w.header["policy"] == "rl"
    assert (tmp_path / "ck" / "rl-rounds.png").stat().st_size > 1000
    m = qf.mesh(*make_domain("holes", 3, 1), policy="sl", weights=tmp_path / "rl.npz")
    assert m.validate() == []
    args.rounds = 2
    state = run(args)                               # resumes after round 1
    assert state["round"] == 2 and len(state["history"]) == 3


def test_recorded_decisions_are_the_networks_own_and_do_not_change_the_mesh():
    from quadfront.learn.rl_rows import decision_rows
    from quadfront.policy.net import mlp_forward, softmax_inplace

    dom, size = _domain()
    w = load_weights(policy="sl")
    plain = qf.mesh(dom, size, policy="sl")
    log = Recording(w.arrays(None))
    m = qf.mesh(dom, size, policy="sl", weights=log)
    assert np.array_equal(m.quads, plain.quads) and np.allclose(m.points, plain.points)
    rows = decision_rows(log.rows())
    assert len(rows["y_a"]) >= len(rows["y_b"]) > 0.5 * m.report()["steps"]
    W = w.arrays(None)
    h, u, o = np.zeros(256), np.zeros(256), np.zeros(8)

    def probs(k, x):
        p, t = W[2 * "abcd".index(k)], W[2 * "abcd".index(k) + 1]
        out = o[:2] if k in "ac" else o[:4]
        mlp_forward(x.astype(np.float64), p, t, out, h, u)
        if k in "ab":
            softmax_inplace(out)
        return out.copy()

    # without noise pi_a's verdict is its argmax; the type is the network's best unless the
    # guard refused it (then a lower-ranked network type), and new vertices are its outputs
    # bounded to the size band
    assert all((probs("a", x)[1] >= 0.5) == bool(y) for x, y in zip(rows["x_a"], rows["y_a"]))
    best = [int(np.argmax(probs("b", x))) == y for x, y in zip(rows["x_b"], rows["y_b"])]
    assert np.mean(best) > 0.8
    close = [np.allclose(probs("c", x), y, atol=0.05) for x, y in zip(rows["x_c"], rows["y_c"])]
    assert np.mean(close) > 0.8
    assert set(np.unique(rows["y_b"])) <= {0, 1, 2, 3}
    log = Recording(w.arrays(None))
    qf.mesh(dom, size, weights=log)                 # the rules make no decision rows
    assert log.rows() == []


def test_store_keeps_decision_rows_across_a_checkpoint(tmp_path):
    spec = (family_of(1, 0), 1, 0)
    rec = episode((str(default_path("sl")), 0, spec, 5, NOISE, True))
    assert rec["valid"] and len(rec["rows"]["x_b"]) > 0
    s = Store(1)
    s.best[0] = 0.0
    assert s.offer(rec)
    s.save(tmp_path / "store")
    t = Store.load(tmp_path / "store")
    got = t.all()[0]["rows"]
    assert set(got) == set(rec["rows"])
    assert all(np.array_equal(got[k], rec["rows"][k]) for k in got)


def test_greedy_exploration_changes_only_close_calls():
    from quadfront.learn.rl_rows import decision_rows

    dom, size = _domain()
    w = load_weights(policy="sl")

    def disagreement(noise, seed):
        seed_noise(seed)
        log = Recording(w.arrays(noise))
        m = qf.mesh(dom, size, policy="sl", weights=log)
        assert m.validate() == []
        rows = decision_rows(log.rows())
        p = w.predict("a", rows["x_a"])
        return float(np.mean((p[:, 1] > p[:, 0]) != rows["y_a"].astype(bool)))

    greedy = [disagreement(NOISE + (1.0,), s) for s in (3, 4)]
    sampled = [disagreement(NOISE, s) for s in (3, 4)]
    # greedy: pi_a's verdict flips only where the noise (1 - eta = 0.01) crosses 1/2
    assert max(greedy) < 0.03 and min(sampled) > 2 * max(greedy) + 0.02


def test_local_reward_sees_an_ep_and_a_bad_quad_only_nearby():
    from quadfront.learn.rl_rows import local_reward

    # a 6 x 6 grid of unit squares: every interior vertex regular, every quad square
    n = 7
    xy = np.array([(i, j) for j in range(n) for i in range(n)], float)
    quads = np.array([(j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i)
                      for j in range(n - 1) for i in range(n - 1)])
    probe = np.array([(1.5, 1.5), (4.5, 4.5), (40.0, 40.0)])
    r = local_reward(xy, quads, probe, 1.2)
    assert r[:2] == pytest.approx([1.0, 1.0]) and np.isnan(r[2])
    # shear the quads near (1.5, 1.5) by moving vertex (1, 1): squareness drops there only
    moved = xy.copy()
    moved[1 * n + 1] += (0.3, 0.2)
    r2 = local_reward(moved, quads, probe, 1.2)
    assert r2[0] < 0.95 and r2[1] == pytest.approx(1.0)


def test_local_credit_keeps_decisions_where_the_episode_beat_the_base_mesh():
    from quadfront.learn.rl_rows import credited_rows, local_reward

    spec = (family_of(1, 0), 1, 0)
    w = str(default_path("sl"))
    base = episode((w, 0, spec, 0, None, True))
    rec = episode((w, 0, spec, 5, NOISE, True))
    assert base["valid"] and rec["valid"]
    radius = 2.0 * base["mesh"]["size"]
    assert all(len(v) == 0 for v in credited_rows(base, base, radius, 0.0).values())
    got = credited_rows(rec, base, radius, 0.0)
    p = rec["rows"]["p_b"]
    adv = (local_reward(rec["mesh"]["points"], rec["mesh"]["quads"], p, radius)
           - local_reward(base["mesh"]["points"], base["mesh"]["quads"], p, radius))
    assert len(got["x_b"]) == int((np.nan_to_num(adv, nan=-1) > 0).sum()) > 0
    assert len(got["x_b"]) < len(p)
    # the reference vertices are in the domain's coordinates: on or inside the mesh
    pts = rec["mesh"]["points"]
    lo, hi = pts.min(0), pts.max(0)
    assert np.all((p >= lo - 1e-9) & (p <= hi + 1e-9))


# (seed 3: with seed 1 neither greedy episode beats the base mesh, so no rows are kept)
@pytest.mark.parametrize("opts", [{"rows": "decisions", "explore": "greedy", "seed": 3},
                                  {"credit": "local"}])
def test_tiny_rl_run_with_decision_rows(tmp_path, opts):
    pytest.importorskip("torch")
    pytest.importorskip("tqdm")
    from quadfront.learn.train_rl import Args, run

    args = Args(domains=2, val_domains=1, rounds=1, episodes=2, workers=1, epochs=1,
                checkpoint=str(tmp_path / "ck"), out=str(tmp_path / "rl.npz"), **opts)
    state = run(args)
    assert state["round"] == 1
    rows = state["history"][1]["rows"]
    assert rows and rows["a"] > 0 and rows["b"] > 0   # the decisions reached the fine-tuning
    m = qf.mesh(*make_domain("holes", 3, 1), policy="sl", weights=tmp_path / "rl.npz")
    assert m.validate() == []


def _rl_explore():
    import importlib.util
    import sys
    from pathlib import Path

    if "rl_explore" in sys.modules:
        return sys.modules["rl_explore"]
    spec = importlib.util.spec_from_file_location(
        "rl_explore", Path(__file__).resolve().parents[1] / "experiments" / "rl_explore.py")
    rl_explore = importlib.util.module_from_spec(spec)
    # importable by name, as a script's __main__ is: numba's disk cache of the kernels it
    # registers records their module and imports it when it loads them in a new process
    sys.modules.setdefault("rl_explore", rl_explore)
    spec.loader.exec_module(rl_explore)
    return sys.modules["rl_explore"]


def test_a_counterfactual_episode_changes_one_decision_and_keeps_the_ones_before():
    """experiments/rl_explore.py --counterfactual: the policy the script registers (the learned
    kernel's public pieces) changes one decision and keeps the ones before it."""
    rl_explore = _rl_explore()
    dom, size = _domain()
    w = load_weights(policy="sl")

    def run(extra):
        log = Recording(w.arrays(None) + extra)
        policy = rl_explore.COUNTERFACTUAL if extra else "sl"
        m = qf.mesh(dom, size, policy=policy, weights=log)
        assert m.validate() == [] and "whole_mesh_by_rules" not in m.info["fallbacks"]
        return m, np.concatenate(log.rows())

    def candidate(r, k):
        """Row index of relax-0 candidate k in a recording, and the type it got (-1: none
        recorded: rejected, or the step came from the rules)."""
        i = int(np.flatnonzero(r[:, 0] == 0)[k])
        t = int(r[i + 1, 1]) if i + 1 < len(r) and r[i + 1, 0] == 1 else -1
        return i, t

    base, rb = run(())
    same, rs = run(rl_explore.force(10**9, 0))      # an index never reached: no change
    assert np.array_equal(same.quads, base.quads) and np.allclose(same.points, base.points)
    assert np.array_equal(rs, rb)
    acc = np.flatnonzero(rb[rb[:, 0] == 0, 1] == 1)
    changed, other_type = [], []
    for change in (0, 1):
        # (accepting with another type first takes effect at a few percent of the candidates:
        # the guard refuses most such quads; look further along until one does, at most 40)
        ks = acc[len(acc) // 3::max(1, len(acc) // 6)][:4] if change == 0 else acc[::3][:40]
        for k in ks:
            if change == 1 and any(other_type):
                break
            m, r = run(rl_explore.force(int(k), change))
            i, t = candidate(rb, int(k))
            assert np.array_equal(r[:i], rb[:i])            # the decisions before it are kept
            if change == 0:
                assert r[i, 1] == 0 and rb[i, 1] == 1       # the verdict reversed
            else:
                assert r[i, 1] == 1                          # still accepted
                # another type is proposed first (the guard or the squareness floor may
                # still refuse it, and the network's best follows)
                other_type.append(candidate(r, int(k))[1] not in (t, -1))
            changed.append(not (np.array_equal(m.quads, base.quads)
                                and m.points.shape == base.points.shape
                                and np.allclose(m.points, base.points)))
    # a vertex rejected can come back to the same quads later, but not every time
    assert any(changed) and any(other_type)


def test_a_logit_shift_moves_every_decision_alike(tmp_path):
    """experiments/rl_explore.py --shift: pi_a's accept margin and pi_b's type logits move by
    the shift on every state, and the shifted networks still mesh validly (a different mesh)."""
    from quadfront.policy.net import save_weights
    from quadfront.policy.state import STATE_DIM

    rl_explore = _rl_explore()
    w = load_weights(policy="sl")
    db = np.array([0.0, 0.5, -0.25, 0.75])
    path = save_weights(tmp_path / "s.npz", rl_explore.shifted(w.layers(), 1.5, db), policy="rl")
    s = load_weights(path)
    x = np.random.default_rng(0).normal(size=(64, STATE_DIM))
    a0, a1 = w.predict("a", x), s.predict("a", x)
    assert np.allclose((a1[:, 1] - a1[:, 0]) - (a0[:, 1] - a0[:, 0]), 1.5)
    assert np.allclose(s.predict("b", x) - w.predict("b", x), db)
    for k in ("c", "d"):
        assert np.array_equal(s.predict(k, x), w.predict(k, x))
    dom, size = _domain()
    base = qf.mesh(dom, size, policy="sl")
    m = qf.mesh(dom, size, policy="sl", weights=s.arrays(None))
    assert base.validate() == [] and m.validate() == []
    assert (m.quads.shape != base.quads.shape or m.points.shape != base.points.shape
            or not np.array_equal(m.quads, base.quads) or not np.allclose(m.points, base.points))


def test_mix_rows_adds_the_asked_share_of_sl_rows_and_none_skips_them():
    """The public pieces experiments/rl_explore.py --fit uses: ``mix_rows`` and ``load_sl_rows``."""
    from quadfront.learn.train_rl import load_sl_rows, mix_rows

    rng = np.random.default_rng(0)
    rows = {f"{p}_{k}": np.arange(10 * (i + 1)) for i, k in enumerate("abcd") for p in "xy"}
    sl = {f"{p}_{k}": -np.arange(100) - 1 for k in "abcd" for p in "xy"}
    out = mix_rows(rows, sl, 0.5, rng)
    for i, k in enumerate("abcd"):
        n = 10 * (i + 1)
        assert len(out[f"x_{k}"]) == n + n // 2 and (out[f"x_{k}"][n:] < 0).all()
        assert np.array_equal(out[f"x_{k}"], out[f"y_{k}"])
    assert load_sl_rows("none") is None
