"""The learned clean-up (quadfront.improve.learned_cleanup) and the edits it shares with the
greedy one (quadfront.improve.edits): every edit keeps the mesh valid, topological apply /
undo restores the mesh exactly, the learned path really runs (its results differ from the
greedy pass's, with edits the greedy pass never makes), and ``--cleanup`` / ``cleanup=``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadfront import examples
from quadfront.bench.suites import heldout
from quadfront.cli import main
from quadfront.errors import OptionError, WeightsError
from quadfront.improve import learned_cleanup as lc
from quadfront.improve.cleanup import reduce_eps
from quadfront.improve.edits import EditMesh
from quadfront.improve.pipeline import DEFAULT_CLEANUP
from quadfront.learn.cleanup_data import capture
from quadfront.meshing import mesh
from quadfront.topology import boundary_vertex_mask
from quadfront.policy import cleanup_net
from quadfront.quality import report
from quadfront.validate import check


def compact(points, quads):
    used = np.unique(quads)
    return points[used], np.searchsorted(used, quads)


@pytest.fixture(scope="module")
def front():
    """The front mesh (before the clean-up) of a held-out domain with many EPs."""
    (case,) = heldout(names=["star5"])
    return case, capture(case.domain, case.size, case.name)


def state(m):
    return ([None if t is None else list(t) for t in m.q], list(m.r),
            {v: set(s) for v, s in m.vq.items() if s}, m.n_used)


def test_apply_and_undo_restore_the_mesh_exactly(front) -> None:
    _case, f = front
    pm = f.pipeline_mesh()
    cut, m = lc.prepare(pm.points, pm.quads, pm.region, pm.fixed())
    s = lc.Search(m)
    before = state(m)
    kinds = set()
    for v in np.flatnonzero(cut.eps)[:40]:
        for edit in s.candidates(int(v), 0):
            token, _delta, _added = s.apply(edit)
            s.undo(token)
            kinds.add(edit[4])
    assert kinds == {"ep_collapse", "ep_flip", "ep_split"}
    assert state(m) == before


def test_every_committed_edit_keeps_the_mesh_valid(front) -> None:
    _case, f = front
    pm = f.pipeline_mesh()
    cut, m = lc.prepare(pm.points, pm.quads, pm.region, pm.fixed())
    s = lc.Search(m)
    rng = np.random.default_rng(3)
    done = {"ep_collapse": 0, "ep_flip": 0, "ep_split": 0}
    for v in rng.permutation(np.flatnonzero(cut.eps))[:60]:
        cands = s.candidates(int(v), 0)
        if not cands:
            continue
        edit = cands[int(rng.integers(len(cands)))]
        if s.commit(edit, neutral=True):
            done[edit[4]] += 1
            points, quads, _region = cut.assemble(m)
            assert check(*compact(points, quads)) == [], edit[4]
    assert min(done.values()) > 0, done


def test_vertex_split_on_a_grid_is_the_inverse_of_a_collapse() -> None:
    x, y = np.meshgrid(np.arange(5.0), np.arange(5.0))
    points = np.stack([x.ravel(), y.ravel()], axis=1)
    idx = np.arange(25).reshape(5, 5)
    quads = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], -1).reshape(-1, 4)
    boundary = boundary_vertex_mask(quads, 25)
    ideal = np.where(boundary, 2, 4)
    ideal[[0, 4, 20, 24]] = 1
    m = EditMesh(points, quads, np.zeros(16, int), boundary, np.zeros(25, bool), ideal=ideal,
                 boundary=boundary, w_ep=lc.W_EP, w_boundary=lc.W_BOUNDARY, spare=2)
    s = lc.Search(m)
    splits = s.splits(12)  # the centre, 4 quads: cut along two opposite edges
    assert splits == []  # every split of a regular vertex adds EPs: none has gain <= 0
    m.w_ep = 0.0  # (weights of zero make every split a candidate)
    m.w_b = 0.0
    splits = s.splits(12)
    assert len(splits) == 2
    token, _d, added = s.apply(splits[0])
    w = m.n_used - 1
    assert sorted(len(m.vq[u]) for u in (12, w)) == [3, 3]
    assert len(added) == 3
    s.undo(token)
    assert m.n_used == 25 and all(len(m.vq[u]) == 4 for u in (6, 7, 8, 11, 12, 13))


@pytest.mark.parametrize("name", ["star5", "disc_3_sectors", "glyph_B"])
def test_learned_cleanup_is_valid_and_not_the_greedy_one(name: str) -> None:
    (case,) = heldout(names=[name])
    greedy = mesh(case.domain, case.size, cleanup="greedy")
    learned = mesh(case.domain, case.size, cleanup="learned")
    assert learned.validate() == []
    assert learned.info["cleanup"] == "learned" and greedy.info["cleanup"] == "greedy"
    assert "ep_split" in learned.info["cleanup_edits"]
    assert "ep_split" not in greedy.info["cleanup_edits"]
    assert (len(learned.quads) != len(greedy.quads)
            or not np.array_equal(learned.quads, greedy.quads))
    q_l, q_g = learned.quality(), greedy.quality()
    assert q_l["ep"] < q_g["ep"]


def test_the_scorer_orders_the_search() -> None:
    """With the shipped scorer and without it the learned pass differs (the scorer is used)."""
    (case,) = heldout(names=["disc_3_sectors"])
    f = capture(case.domain, case.size, case.name)
    pm = f.pipeline_mesh()
    a = lc.reduce_eps_learned(pm.points, pm.quads, pm.region, pm.fixed(),
                              scorer=lc.shipped_scorer())
    b = lc.reduce_eps_learned(pm.points, pm.quads, pm.region, pm.fixed(), scorer=None)
    assert check(*compact(a[0], a[1])) == [] and check(*compact(b[0], b[1])) == []
    assert a[3] != b[3] or not np.array_equal(a[1], b[1])


def test_cleanup_option_values() -> None:
    (case,) = heldout(names=["l_shape"])
    assert mesh(case.domain, case.size, cleanup=True).info["cleanup"] == DEFAULT_CLEANUP
    assert mesh(case.domain, case.size).info["cleanup"] == DEFAULT_CLEANUP
    assert mesh(case.domain, case.size, cleanup=False).info["cleanup"] == "none"
    with pytest.raises(OptionError, match="cleanup must be one of"):
        mesh(case.domain, case.size, cleanup="smart")


def test_cli_cleanup_option(capsys: pytest.CaptureFixture[str]) -> None:
    path = str(examples.path("square_hole"))
    assert main(["mesh", path, "--cleanup", "learned", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cleanup"] == "learned"
    assert main(["mesh", path, "--cleanup", "none", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["cleanup_edits"] == {}
    assert main(["mesh", path, "--cleanup", "learned", "--no-cleanup"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "contradicts" in err[0]
    assert main(["mesh", path, "--cleanup", "smart"]) == 2
    assert "invalid choice: 'smart'" in capsys.readouterr().err


def test_a_stale_weights_file_is_refused(tmp_path) -> None:
    layers = [(np.zeros((4, 3)), np.zeros(4)), (np.zeros((1, 4)), np.zeros(1))]
    path = cleanup_net.save_scorer(tmp_path / "w.npz", layers, feature_schema=0)
    with pytest.raises(WeightsError, match="retrain"):
        cleanup_net.load_scorer(path, lc.FEATURE_SCHEMA, len(lc.FEATURES))
    with pytest.raises(WeightsError, match="not found"):
        cleanup_net.load_scorer(tmp_path / "none.npz", lc.FEATURE_SCHEMA, len(lc.FEATURES))
    scorer = lc.shipped_scorer()
    assert scorer.header["feature_dim"] == len(lc.FEATURES)
    assert "command" in scorer.header["training"]


def test_greedy_is_unchanged_by_the_shared_edits(front) -> None:
    """The greedy pass never splits and keeps its two counters."""
    _case, f = front
    pm = f.pipeline_mesh()
    *_rest, counts = reduce_eps(pm.points, pm.quads, pm.region, pm.fixed())
    assert set(counts) == {"ep_collapse", "ep_flip"}


def test_expert_iteration_rows_train_a_scorer(front, tmp_path) -> None:
    """The teacher's search labels its candidates; a scorer trained on them ranks the
    positive rows above the negative ones (torch, the training stack)."""
    pytest.importorskip("torch")
    from quadfront.learn import train_cleanup

    _case, f = front
    x, y = train_cleanup._rows_task((f, None, 3, None, 200, True))
    assert x.shape == (len(y), len(lc.FEATURES)) and 0.1 < y.mean() < 0.95
    args = train_cleanup.Args(epochs=30, width=16, blocks=1, batch=64)
    layers = train_cleanup.train_scorer(x, y, args, seed=0)
    path = cleanup_net.save_scorer(tmp_path / "s.npz", layers, lc.FEATURE_SCHEMA)
    logits = cleanup_net.load_scorer(path, lc.FEATURE_SCHEMA, len(lc.FEATURES)).logits(x)
    pos, neg = logits[y == 1], logits[y == 0]
    auc = (pos[:, None] > neg[None, :]).mean()
    assert auc > 0.6


def test_slack_chains_pass_through_higher_energies_and_stay_valid(front) -> None:
    """``slack`` lets a chain rise before it falls: its searches find chains that plain
    EP-neutral searches do not, and the committed result is still a valid mesh with no more
    EPs than before."""
    _case, f = front
    pm = f.pipeline_mesh()
    cut, m = lc.prepare(pm.points, pm.quads, pm.region, pm.fixed())
    plain = lc.Search(m, beam=None, budget=200, found=1000, threshold=-np.inf)
    loose = lc.Search(m, beam=None, budget=200, found=1000, threshold=-np.inf, slack=2.0)
    extra = 0
    for v in np.flatnonzero(cut.eps)[:30]:
        a = {repr(c) for _e, _n, c in plain.search(int(v))}
        extra += sum(repr(c) not in a for _e, _n, c in loose.search(int(v)))
    assert extra > 0
    points, quads, _region, _counts = lc.reduce_eps_learned(
        pm.points, pm.quads, pm.region, pm.fixed(), beam=None, budget=200, found=1000,
        threshold=-np.inf, slack=2.0, depth=5)
    assert check(*compact(points, quads)) == []
    before = report(*compact(pm.points, pm.quads))["ep"]
    assert report(*compact(points, quads))["ep"] < before


def test_the_default_is_learned_and_greedy_with_boundary_layers() -> None:
    from quadfront.improve.pipeline import LAYERS_CLEANUP

    assert DEFAULT_CLEANUP == "learned" and LAYERS_CLEANUP == "greedy"
    (case,) = heldout(names=["annulus"])
    plain = mesh(case.domain, case.size)
    layered = mesh(case.domain, case.size, boundary_layers=1)
    asked = mesh(case.domain, case.size, boundary_layers=1, cleanup="learned")
    assert plain.info["cleanup"] == "learned" and "ep_split" in plain.info["cleanup_edits"]
    assert layered.info["cleanup"] == "greedy" and asked.info["cleanup"] == "learned"
    for m in (plain, layered, asked):
        assert m.validate() == []


def test_greedy_first_runs_the_greedy_pass_then_the_chains(front) -> None:
    """``greedy_first``: the greedy pass's edits, then chains (splits included) around the EPs
    it leaves; fewer EPs than the greedy pass alone, and a valid mesh."""
    _case, f = front
    pm = f.pipeline_mesh()
    g = reduce_eps(pm.points, pm.quads, pm.region, pm.fixed())
    both = lc.reduce_eps_learned(pm.points, pm.quads, pm.region, pm.fixed(),
                                 scorer=lc.shipped_scorer(), greedy_first=True)
    assert check(*compact(both[0], both[1])) == []
    assert both[3]["ep_collapse"] >= g[3]["ep_collapse"] and both[3]["ep_split"] > 0
    assert report(*compact(both[0], both[1]))["ep"] < report(*compact(g[0], g[1]))["ep"]


def test_the_inlined_candidates_are_the_edits_of_the_reference(front) -> None:
    """``_candidates.extended_candidates`` (with its flips memo) and the scorer's batched
    forward pass give exactly what the per-edit reference code gives, at every EP of a front
    mesh and of the meshes one and two edits away; ``EditMesh.energy_of`` is ``energy``."""
    _case, f = front
    pm = f.pipeline_mesh()
    cut, m = lc.prepare(pm.points, pm.quads, pm.region, pm.fixed())
    s = lc.Search(m)
    eps = [int(v) for v in np.flatnonzero(cut.eps)]
    rng = np.random.default_rng(3)
    seen = {"ep_collapse": 0, "ep_flip": 0, "ep_split": 0}

    def same_at(vs, memo):
        for u in vs:
            if m.vq[u] and m.is_ep(u):
                got = s.candidates(u, 0, memo)
                assert got == s.candidates_by_edit(u, 0)
                assert [type(e[0]) for e in got] == [type(e[0]) for e in s.candidates_by_edit(u, 0)]
                for e in got:
                    seen[e[4]] += 1

    for v in eps[:30]:
        same_at([v], None)
        cands = s.candidates(v, 0)
        for e in [cands[i] for i in rng.permutation(len(cands))[:3]]:
            parts: dict = {}
            verts = {u for i in e[1] for u in m.q[i]}
            assert m.energy_of(verts, parts) == m.energy(verts)[0]
            token, _d, added = s.apply(e, parts)
            touched = sorted({u for t in added for u in t})
            same_at(touched, {})
            for e2 in s.candidates(touched[0], 0)[:2] if m.is_ep(touched[0]) else []:
                t2, _d2, added2 = s.apply(e2)
                same_at(sorted({u for t in added2 for u in t}), {})
                s.undo(t2)
            s.undo(token)
    assert min(seen.values()) > 0
    x = rng.normal(size=(7, len(lc.FEATURES)))
    sc = lc.shipped_scorer()
    from quadfront.policy.net import forward_numpy

    assert np.array_equal(sc.logits(x), forward_numpy(x, sc.params, sc.table)[:, 0])
