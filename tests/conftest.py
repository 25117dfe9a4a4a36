"""Shared test fixtures and the learned-policy net.

The net: a learned policy (sl, rl) whose mesh the guard refused is re-meshed by ``rules`` and
counted as ``info["fallbacks"]["whole_mesh_by_rules"]``; a test of sl or rl passing on that mesh
would pass on the rules' work. ``quadfront.mesh`` is wrapped for the whole session (before any
test module imports it, and the package imports ``mesh`` lazily everywhere else), every mesh it
returns in a test is recorded, and a test fails if any of its meshes was re-meshed by rules,
unless it is marked ``@pytest.mark.remeshed_by_rules`` (the one test of that fallback itself);
it fails too if the rules proposed most of a learned mesh's steps (``rules_fallback``).
Meshes made in worker processes (bench --jobs N, the CLI in a subprocess) are not seen here: the
tests of those check ``assert_learned`` on their own records.
"""
from __future__ import annotations

import functools
import os

import numpy as np
import pytest

import quadfront
import quadfront.meshing as _meshing

# the numba kernels compile in whichever test meshes first on a fresh machine (CI): their
# notice on stderr would break the tests of a command's stderr (tests/test_kernels.py tests it)
os.environ["QUADFRONT_NOTICE"] = "0"

_SEEN: list = []
# a learned mesh whose steps were proposed by the rules more often than this is the rules' work
# (the shipped networks: at most ~31 % on the digest sets' domains, most under 15 %)
MAX_RULES_SHARE = 0.5
_original_mesh = _meshing.mesh


@functools.wraps(_original_mesh)
def _recording_mesh(*args, **kwargs):
    m = _original_mesh(*args, **kwargs)
    _SEEN.append(m)
    return m


_meshing.mesh = _recording_mesh
quadfront.mesh = _recording_mesh


def pytest_configure(config) -> None:
    config.addinivalue_line(
        "markers", "remeshed_by_rules: the test expects a learned mesh re-meshed by rules")


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    """The test's own call fails if any learned mesh it made was re-meshed by rules."""
    del _SEEN[:]
    try:
        result = yield
    finally:
        seen, _SEEN[:] = list(_SEEN), []
    if item.get_closest_marker("remeshed_by_rules"):
        return result
    problems = learned_mesh_problems(seen)
    if problems:
        pytest.fail("; ".join(problems) + ": the test ran on the rules' work", pytrace=False)
    return result


def learned_mesh_problems(meshes) -> list[str]:
    """Why these meshes are not the learned policies' own work (empty when they are)."""
    learned = [m for m in meshes if isinstance(getattr(m, "info", None), dict)
               and m.info.get("policy") in ("sl", "rl", "net")]
    out = []
    bad = [m.info["policy"] for m in learned if m.info["fallbacks"].get("whole_mesh_by_rules")]
    if bad:
        out.append(f"a learned mesh ({', '.join(bad)}) was thrown away and re-meshed by rules "
                   "(whole_mesh_by_rules)")
    ruled = [f"{m.info['policy']} {rules_share(m):.0%}" for m in learned
             if rules_share(m) > MAX_RULES_SHARE]
    if ruled:
        out.append(f"the rules proposed most steps of a learned mesh ({', '.join(ruled)} of its "
                   "steps by rules_fallback)")
    return out


def rules_share(m) -> float:
    """Share of the engine's steps where the learned policy had no valid proposal and the
    rules proposed instead (``rules_fallback`` / steps)."""
    steps = m.info.get("steps", 0)
    return m.info["fallbacks"].get("rules_fallback", 0) / steps if steps else 0.0


def assert_learned(m, rules_mesh=None, max_rules_share: float = MAX_RULES_SHARE) -> None:
    """``m`` is a learned policy's own mesh: not re-meshed by rules, most steps proposed by the
    networks, and (given ``rules_mesh``, the rules' mesh of the same input) not the rules' mesh."""
    fb = m.info["fallbacks"]
    assert m.info["policy"] in ("sl", "rl", "net"), m.info["policy"]
    assert not fb.get("whole_mesh_by_rules"), f"re-meshed by rules: {m.info.get('refused_mesh')}"
    assert rules_share(m) <= max_rules_share, f"rules proposed {rules_share(m):.0%} of the steps"
    if rules_mesh is not None:
        same = (m.points.shape == rules_mesh.points.shape and m.quads.shape == rules_mesh.quads.shape
                and np.array_equal(m.points, rules_mesh.points)
                and np.array_equal(m.quads, rules_mesh.quads))
        assert not same, "the learned mesh is the rules' mesh"


@pytest.fixture
def learned():
    """``learned(m, rules_mesh=None)``: assert ``m`` is a learned policy's own mesh."""
    return assert_learned
