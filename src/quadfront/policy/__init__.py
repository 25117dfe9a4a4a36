"""Policies: a policy proposes each front update; the engine's guard disposes.

A policy is one module that registers a name (``registry.register``): ``rules``
(policy/rules.py) is the classical advancing-front policy and the fallback of every learned
one; ``sl`` and ``rl`` (policy/learned.py) are the learned kernel with the supervised and the
reinforcement-learned weights. ``state.py`` is the observation the learned policies read,
``net.py`` their networks and weights files.
"""
from quadfront.policy.registry import Bound, Names, Policy, get, names, no_commit, register

from quadfront.policy import rules as _rules  # noqa: E402,F401,I001  (registers "rules")
from quadfront.policy import learned as _learned  # noqa: E402,F401  (registers "sl", "rl")
from quadfront.policy import ranker as _ranker  # noqa: E402,F401  (registers "net")

REPATCH_POLICY = "rules"
"""The policy of the boundary layers' re-meshed annulus (``layers.band``), of the clean-up
trainer's front meshes, and of the loops the front leaves (``engine.closure``) and the patches
the pipeline re-meshes (``improve.repatch``) unless the policy that meshed the region
advances them itself (``register(..., repatch=True)``: ``net``)."""

__all__ = ["REPATCH_POLICY", "Bound", "Names", "Policy", "get", "names", "no_commit", "register"]
