"""The policy registry: a policy is one file that registers a name and two numba kernels.

A policy module calls ``register(name, propose, commit, bind=...)`` at import:

* ``propose(front, n, PR, buf, relax, W, X) -> count`` and ``commit(front, n, PR, best, W,
  X)`` are the kernels of the engine protocol (``engine/protocol.py``): proposal rows for
  reference node ``n``, best first, and the notice of the row the guard accepted;
* ``bind(weights) -> Bound`` (optional) turns the ``weights`` option of ``mesh()`` into the
  arrays ``W`` the kernels read and a ``scratch(W, max_steps) -> X`` factory of per-region
  work arrays; without it ``W`` and ``X`` are placeholders and ``weights`` is ignored.

``mesh(policy=name)``, the CLI's ``--policy`` and ``quadfront.POLICIES`` read the names
registered here; the engine sees only the kernel id (``protocol.register_kernels``).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numba import njit

from ..engine.protocol import register_kernels
from ..errors import OptionError


@dataclass(frozen=True)
class Bound:
    """A policy ready to mesh: its kernel id, its arrays ``W`` and its scratch factory."""

    kernel: int
    W: tuple
    scratch: Callable[[tuple, int], tuple]
    repatch: bool = False
    """True: the loops the front leaves and the patches the pipeline re-meshes are advanced by
    this policy too; False: by ``rules``."""


@dataclass(frozen=True)
class Policy:
    """A registered policy (``register``)."""

    name: str
    kernel: int
    bind: Callable[[Any], Bound]
    doc: str = ""


@njit(cache=True, inline="always")
def no_commit(S, n, PR, best, W, X):
    """The commit kernel of a policy that keeps no counters or records of its own."""
    return


def _placeholder_scratch(W: tuple, max_steps: int) -> tuple:
    return (np.zeros(1),)


_REGISTRY: dict[str, Policy] = {}


def register(name: str, propose, commit=no_commit, *,
             bind: Callable[[int, Any], Bound] | None = None, doc: str = "",
             repatch: bool = False) -> Policy:
    """Register a policy ``name`` with its numba kernels (see the module docstring).

    ``bind(kernel, weights)`` receives the kernel id to put into the ``Bound`` it returns.
    ``repatch``: the policy also advances the loops its front leaves and the patches the
    pipeline re-meshes (else the rules do). Registering a name again replaces it.
    """
    kernel = register_kernels(propose, commit)
    if bind is None:
        def bind(kernel, weights):
            return Bound(kernel, (np.zeros(1),), _placeholder_scratch)

    def bound(weights=None):
        b = bind(kernel, weights)
        return replace(b, repatch=repatch) if b.repatch != repatch else b
    pol = Policy(name, kernel, bound, doc)
    _REGISTRY[name] = pol
    return pol


def get(name: str) -> Policy:
    """The registered policy ``name``; OptionError naming the available ones otherwise."""
    if name not in _REGISTRY:
        raise OptionError(f"unknown policy '{name}' (available: {', '.join(names())})")
    return _REGISTRY[name]


def names() -> tuple[str, ...]:
    """The registered policy names, in registration order."""
    return tuple(_REGISTRY)


class Names(Sequence):
    """A live view of the registered names (``quadfront.POLICIES``)."""

    def __getitem__(self, i):
        return names()[i]

    def __len__(self) -> int:
        return len(_REGISTRY)

    def __contains__(self, name) -> bool:
        return name in _REGISTRY

    def __repr__(self) -> str:
        return repr(names())
