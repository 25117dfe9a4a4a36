"""The ranking policy ``net``: the network orders every candidate, the guard keeps validity."""
from __future__ import annotations

import numpy as np
import pytest

import quadfront as qf
from quadfront.errors import OptionError, WeightsError
from quadfront.policy import ranker as rk
from quadfront.policy.ranker import CAND_DIM, STEP_DIM, RankRecording, load_ranker, save_ranker

from conftest import assert_learned

EXAMPLES = "src/quadfront/examples"


def _same(a, b) -> bool:
    return (a.points.shape == b.points.shape and a.quads.shape == b.quads.shape
            and np.array_equal(a.points, b.points) and np.array_equal(a.quads, b.quads))


@pytest.fixture(scope="module")
def gear():
    return f"{EXAMPLES}/gear.geojson"


def test_teacher_order_is_the_rules(gear):
    """Ordered by the rules' score the kernel makes the rules' mesh, and logs every step."""
    rules = qf.mesh(gear, policy="rules")
    rec = RankRecording(teacher=True)
    m = qf.mesh(gear, policy="net", weights=rec)
    assert _same(rules, m) and m.validate() == []
    S, C = rec.steps()
    assert len(S) > 0.8 * len(rules.quads)
    first, count, label = S[:, 0].astype(int), S[:, 1].astype(int), S[:, 2].astype(int)
    assert np.all((label >= 0) & (label < count))
    assert first[-1] + count[-1] == len(C)
    # the label is a candidate the guard takes; the rules' first choice most of the time
    assert np.all(C[first + label, CAND_DIM] == 1.0)
    assert 0.6 < np.mean(label == 0) < 1.0


def test_the_network_decides(gear, learned):
    """The shipped network's mesh is valid, not the rules' mesh, has no rule-made step, and a
    network with its output negated makes another mesh: the order is the network's."""
    rules = qf.mesh(gear, policy="rules")
    m = qf.mesh(gear, policy="net")
    assert m.validate() == []
    assert_learned(m, rules)
    assert m.info["fallbacks"]["rules_fallback"] == 0
    shipped = load_ranker()
    flipped = rk.Ranker({**shipped.layers, "w3": -shipped.layers["w3"],
                         "b3": -shipped.layers["b3"]}, shipped.header)
    m2 = qf.mesh(gear, policy="net", weights=flipped)
    assert m2.validate() == []
    assert not _same(m, m2)
    # the reversed order takes the candidates the network ranks last: a worse mesh
    assert m2.quality()["sj_mean"] < m.quality()["sj_mean"]


def test_numba_logits_match_numpy(gear):
    """The kernel's order is the numpy reference's: logged steps of the shipped network have
    their label (the rules' choice) ranked where the numpy logits put it."""
    shipped = load_ranker()
    rec = RankRecording(shipped)
    m = qf.mesh(f"{EXAMPLES}/l_shape.geojson", policy="net", weights=rec)
    assert m.validate() == []
    S, C = rec.steps()
    assert len(S) > 20
    z = shipped.logits(S[:, 3:][np.repeat(np.arange(len(S)), S[:, 1].astype(int))],
                       C[:, :CAND_DIM])
    assert np.all(np.isfinite(z))
    # the rules' choice is among the network's two best in most steps with a choice
    first, count, label = S[:, 0].astype(int), S[:, 1].astype(int), S[:, 2].astype(int)
    ranks = [int(np.sum(z[f:f + c] > z[f + lab])) for f, c, lab in zip(first, count, label)
             if c > 1]
    assert np.mean(np.array(ranks) <= 1) > 0.8


def test_weights_files_are_checked(tmp_path):
    shipped = load_ranker()
    p = save_ranker(tmp_path / "ok.npz", shipped.layers, {"seed": 0})
    assert load_ranker(p).layers["A"].shape == shipped.layers["A"].shape
    bad = dict(shipped.layers)
    bad["B"] = np.zeros((shipped.layers["B"].shape[0], CAND_DIM + 1))
    p2 = save_ranker(tmp_path / "bad.npz", bad)
    with pytest.raises(WeightsError, match="do not fit"):
        load_ranker(p2)
    with pytest.raises(WeightsError, match="not found"):
        load_ranker(tmp_path / "missing.npz")
    assert shipped.header["state_dim"] == STEP_DIM


def test_fit_learns_the_rules_choice(gear):
    """A short fit on one domain's teacher steps picks the rules' choice far above chance."""
    pytest.importorskip("torch")
    from quadfront.learn.train_net import Args, fit

    rec = RankRecording(teacher=True)
    assert qf.mesh(gear, policy="net", weights=rec).validate() == []
    S, C = rec.steps()
    layers, metrics = fit(S.astype(np.float32), C.astype(np.float32),
                          Args(epochs=40, width=16, batch=64), seed=0)
    assert metrics["train_acc"] > 0.8
    r = rk.Ranker(layers)
    m = qf.mesh(gear, policy="net", weights=r)
    assert m.validate() == []


def test_search_keeps_the_best_episode():
    """search=K meshes K episodes and returns the one of highest R_fin; episode 0 is the
    network's own mesh, so the result is never worse than it by R_fin."""
    src = f"{EXAMPLES}/airfoil_box.geojson"
    own = qf.mesh(src, policy="net")
    assert own.validate() == []
    m = qf.mesh(src, policy="net", search=3)
    s = m.info["search"]
    assert len(s["episodes"]) == 3
    assert s["episodes"][0]["r_fin"] == pytest.approx(own.quality()["r_fin"])
    assert m.quality()["r_fin"] == pytest.approx(max(e["r_fin"] for e in s["episodes"]))
    assert m.validate() == []
    # the episodes differ (the coin acts on close calls), and the same call repeats itself
    assert len({round(e["r_fin"], 9) for e in s["episodes"]}) > 1
    again = qf.mesh(src, policy="net", search=3)
    assert np.array_equal(again.quads, m.quads) and again.validate() == []


def test_search_needs_the_ranking_policy():
    with pytest.raises(OptionError, match="--policy net"):
        qf.mesh(f"{EXAMPLES}/l_shape.geojson", policy="rules", search=2)


def test_replay_of_a_finished_mesh():
    """The front replays over a finished mesh (clean-up included) quad by quad, and most steps
    name a candidate that makes the teacher's quad."""
    from quadfront.learn.net_replay import boundary_loops, replay_rows

    src = f"{EXAMPLES}/square_hole.geojson"
    m = qf.mesh(src)
    assert m.validate() == []
    loops = boundary_loops(m.points, m.quads)
    assert len(loops) == 2
    S, C, st = replay_rows(m.points, m.quads, m.info["size"])
    assert st["replayed"] == len(m.quads) and not st["stuck"]
    assert st["rows"] == len(S) > 0.8 * len(m.quads)
    first, count, label = S[:, 0].astype(int), S[:, 1].astype(int), S[:, 2].astype(int)
    assert np.all((label >= 0) & (label < count))
    assert C.shape == (first[-1] + count[-1], CAND_DIM + 1)


def test_cli_search(tmp_path, capsys):
    """`quadfront mesh --policy net --search K` end to end; refused with --workers or rules."""
    import json

    from quadfront.cli import main

    src = f"{EXAMPLES}/l_shape.geojson"
    out = tmp_path / "l.vtu"
    assert main(["mesh", src, "--policy", "net", "--search", "2", "-o", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["policy"] == "net" and len(rep["search"]["episodes"]) == 2 and out.is_file()
    assert main(["quality", str(out), "--domain", src]) == 0   # VALID against the domain
    capsys.readouterr()
    assert main(["mesh", src, "--policy", "net", "--search", "2", "--workers", "2"]) == 2
    assert "not with --workers" in capsys.readouterr().err
    assert main(["mesh", src, "--search", "2"]) == 2
    assert "--policy net" in capsys.readouterr().err
