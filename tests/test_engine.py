"""The advancing-front engine's capacities: the front grid's entry store grows and the run
resumes (engine.advance, front.grow_grid); the loop's callback hook."""
from __future__ import annotations

import math

import numpy as np
import pytest

import quadfront as qf
import quadfront.engine.advance as engine_advance
from quadfront.engine import front


@pytest.mark.parametrize("name,policy", [("square_hole", "rules"), ("gear", "rules"),
                                         ("two_regions", "sl")])
def test_a_full_grid_grows_and_the_run_resumes_to_the_same_mesh(monkeypatch, name, policy):
    """Every front state starts with a sixteenth of its grid store: the engine fills it, grows
    it and resumes, and the mesh is the one an ample store gives, bit for bit."""
    full = qf.mesh(qf.examples.path(name), policy=policy)
    assert full.validate() == []
    make, grow = front.new_front, front.grow_grid
    grown = []

    def small(*args, **kwargs):
        S = make(*args, **kwargs)
        GE = S.GE
        S = S._replace(GE=np.zeros((max(64, GE.shape[0] // 16), GE.shape[1]), GE.dtype))
        front.grid_compact(S)      # consistent with the small store, or full at once
        return S

    def counted(S):
        grown.append(S.GE.shape[0])
        return grow(S)

    monkeypatch.setattr(engine_advance.F, "new_front", small)
    monkeypatch.setattr(engine_advance.F, "grow_grid", counted)
    m = qf.mesh(qf.examples.path(name), policy=policy)
    assert grown
    assert m.validate() == []
    assert m.quads.shape == full.quads.shape and np.array_equal(m.quads, full.quads)
    assert np.array_equal(m.points, full.points)


def test_a_densely_traced_outline_is_meshed_by_the_front_not_the_step_bound():
    """800 noisy vertices on a wavy circle: the noise keeps hundreds of input corners (turning
    over 30 degrees), so the seeds are tiny and the interior coarse; the front's long interior
    edges filled the grid store sized from the boundary, and the engine stopped there (its step
    bound counted, the rest left to the last-resort closures)."""
    rng = np.random.default_rng(7)
    t = np.linspace(0, 2 * math.pi, 800, endpoint=False)
    r = 1 + 0.1 * np.sin(5 * t) + 0.003 * rng.standard_normal(800)
    ring = np.c_[r * np.cos(t), r * np.sin(t)]
    m = qf.mesh(qf.Domain.from_rings(ring))
    assert m.validate() == []
    assert m.info["fallbacks"].get("step_bound", 0) == 0
    assert m.quality()["sj_mean"] > 0.9


def test_the_callback_sees_the_front_as_it_advances_and_changes_nothing(monkeypatch):
    """mesh(callback=...) reaches the advancing loop of each region: it pauses every
    CALLBACK_EVERY steps and at the end, with the named front and the step count."""
    from quadfront.engine.protocol import C_NQ, Front

    path = qf.examples.path("two_regions")
    plain = qf.mesh(path, policy="sl")
    seen = []

    def callback(S, step):
        assert isinstance(S, Front)
        seen.append((step, int(S.C[C_NQ])))

    monkeypatch.setattr(engine_advance, "CALLBACK_EVERY", 50)
    m = qf.mesh(path, policy="sl", callback=callback)
    assert np.array_equal(m.quads, plain.quads) and np.array_equal(m.points, plain.points)
    assert m.info == {**plain.info, "time_s": m.info["time_s"]}
    steps = [s for s, _ in seen]
    assert len(seen) > 4 and steps[0] == 50 and steps[1] == 100
    # two regions: the steps rise within each and restart for the second
    assert sum(b < a for a, b in zip(steps, steps[1:])) == 1
    assert sum(s for s, b in zip(steps, steps[1:] + [0]) if b < s) == m.info["steps"]
