"""The policy registry: a policy is one module that registers a name and its kernels.

The toy policy below is the whole of a new policy: it takes the rules' proposal rows and
prefers type 1 (every other row's score lowered by a tenth, the rows re-sorted), registers
itself, and meshes through the public API.
"""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit

import quadfront as qf
from quadfront.engine.protocol import COL_SCORE, COL_TYPE, PR_COLS, T_ONE
from quadfront.policy import register
from quadfront.policy.rules import rules_propose


@njit(cache=True)
def toy_propose(S, n, PR, buf, relax, W, X):
    """The rules' rows, every row but type 1 scored 0.9 times lower, best first again."""
    cnt = rules_propose(S, n, PR, buf, relax)
    for i in range(cnt):
        if int(PR[i, COL_TYPE]) != T_ONE:
            PR[i, COL_SCORE] *= 0.9
    for i in range(1, cnt):      # insertion sort by score, descending (stable)
        j = i
        while j > 0 and PR[j, COL_SCORE] > PR[j - 1, COL_SCORE]:
            for c in range(PR_COLS):
                t = PR[j, c]
                PR[j, c] = PR[j - 1, c]
                PR[j - 1, c] = t
            j -= 1
    return cnt


register("toy", toy_propose, doc="tests/test_policy_registry.py: the rules, preferring type 1")


def test_a_policy_defined_here_meshes_through_the_public_api():
    assert "toy" in qf.POLICIES and "rules" in qf.POLICIES
    path = qf.examples.path("square_hole")
    toy = qf.mesh(path, policy="toy")
    rules = qf.mesh(path, policy="rules")
    assert toy.validate() == [] and "whole_mesh_by_rules" not in toy.info["fallbacks"]
    assert toy.info["policy"] == "toy" and toy.info["fallbacks"]["rules_fallback"] == 0
    assert toy.quads.shape != rules.quads.shape or not np.array_equal(toy.quads, rules.quads)


def test_an_unknown_policy_names_the_registered_ones():
    with pytest.raises(qf.OptionError, match="available: rules, sl, rl"):
        qf.mesh(qf.examples.path("square_hole"), policy="nope")


def test_the_learned_policies_count_their_rules_fallback_and_rules_none():
    path = qf.examples.path("square_hole")
    assert qf.mesh(path, policy="rules").info["fallbacks"]["rules_fallback"] == 0
    assert qf.mesh(path, policy="sl").info["fallbacks"]["rules_fallback"] > 0


def test_there_is_no_seed_to_give(capsys):
    """No policy draws a random number when meshing (the RL exploration noise is seeded by
    ``policy.learned.seed_noise`` and reached only through training weights), so the seed
    option that changed nothing is gone: the CLI refuses ``--seed`` and ``mesh`` ``seed_value``."""
    from quadfront.cli import main

    assert main(["mesh", "square_hole", "--seed", "1"]) == 2
    assert "--seed" in capsys.readouterr().err
    with pytest.raises(TypeError, match="seed_value"):
        qf.mesh(qf.examples.path("square_hole"), seed_value=1)
