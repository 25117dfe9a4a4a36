"""The closures of leftover loops on windows (engine.local_close) make the whole-mesh mesh."""
import numpy as np
import pytest

import quadfront
from quadfront.bench.suites import heldout
from quadfront.engine import local_close


@pytest.mark.parametrize("name", ["random_n76", "coastline"])
def test_windows_give_the_whole_mesh_closures(monkeypatch, name):
    case = heldout(names=[name])[0]
    monkeypatch.setattr(local_close, "LOCAL_MIN_QUADS", 10**9)   # close_remaining
    whole = quadfront.mesh(case.domain, size=case.size)
    used = []
    closed = local_close.Buffers.close_on_window

    def counted(self, *a, **k):
        ok = closed(self, *a, **k)
        used.append(ok)
        return ok

    monkeypatch.setattr(local_close, "LOCAL_MIN_QUADS", 0)           # every loop on a window
    monkeypatch.setattr(local_close.Buffers, "close_on_window", counted)
    win = quadfront.mesh(case.domain, size=case.size)
    assert sum(used) >= 19          # random_n76: 68 loops, 26 re-advances; coastline 146 loops
    assert np.array_equal(whole.quads, win.quads)
    assert np.array_equal(whole.points, win.points)
    assert whole.info["fallbacks"] == win.info["fallbacks"]
    assert not win.validate()


def test_window_is_quads_within():
    from quadfront.topology import quads_within

    case = heldout(names=["annulus"])[0]
    m = quadfront.mesh(case.domain, size=case.size)
    buf = local_close.Buffers(m.points, m.quads, np.zeros(len(m.points), np.int64))
    rng = np.random.default_rng(3)
    dead = rng.choice(len(m.quads), 40, replace=False)
    buf.alive[dead] = False
    again = dead[:25]                      # appended again: found by the scan of new rows
    buf._grow_quads(len(again))
    buf.Q[buf.n_q:buf.n_q + len(again)] = m.quads[again]
    buf.alive[buf.n_q:buf.n_q + len(again)] = True
    buf.n_q += len(again)
    quads = buf.Q[:buf.n_q]
    live = np.flatnonzero(buf.alive[:buf.n_q])
    for _ in range(20):
        verts = rng.choice(len(m.points), 3, replace=False)
        for rings in (1, 2, 5):
            want = live[quads_within(quads[live], verts, rings)]
            assert np.array_equal(buf.window(verts, rings), want)
