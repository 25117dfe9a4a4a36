"""The learned-policy net of conftest.py can fail: a learned mesh re-meshed by rules, or one
whose steps the rules proposed, is reported; the networks' own mesh is not."""
from __future__ import annotations

import copy

import pytest
from conftest import assert_learned, learned_mesh_problems

import quadfront


@pytest.fixture(scope="module")
def meshes():
    path = quadfront.examples.path("square_hole")
    return {p: quadfront.mesh(path, policy=p) for p in quadfront.POLICIES}


@pytest.mark.parametrize("policy", ["sl", "rl"])
def test_a_learned_mesh_is_its_own(meshes, policy: str) -> None:
    assert learned_mesh_problems([meshes[policy]]) == []
    assert_learned(meshes[policy], meshes["rules"])


@pytest.mark.parametrize("policy", ["sl", "rl"])
def test_a_learned_mesh_remeshed_by_rules_is_caught(meshes, policy: str) -> None:
    m = copy.deepcopy(meshes["rules"])          # what the fallback returns: rules' mesh, ...
    m.info["policy"] = policy                   # ... reported under the learned policy's name
    m.info["fallbacks"]["whole_mesh_by_rules"] = 1
    assert "whole_mesh_by_rules" in " ".join(learned_mesh_problems([meshes["rules"], m]))
    with pytest.raises(AssertionError, match="re-meshed by rules"):
        assert_learned(m)
    del m.info["fallbacks"]["whole_mesh_by_rules"]
    with pytest.raises(AssertionError, match="the rules' mesh"):
        assert_learned(m, meshes["rules"])


def test_a_learned_mesh_the_rules_proposed_is_caught(meshes) -> None:
    m = copy.deepcopy(meshes["sl"])
    m.info["fallbacks"]["rules_fallback"] = int(0.6 * m.info["steps"]) + 1
    assert "rules_fallback" in " ".join(learned_mesh_problems([m]))
    with pytest.raises(AssertionError, match="rules proposed"):
        assert_learned(m)
