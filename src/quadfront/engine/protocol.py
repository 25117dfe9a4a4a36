"""The engine–policy protocol: the front's named fields, update types, proposal rows, counters.

Everything a policy kernel and the engine agree on lives here, and nothing else does:

* ``Front``: the whole front of one region as a named tuple of arrays (numba types it as a
  heterogeneous tuple, so ``front.FN`` compiles to the same code as a positional read);
  the column constants of its tables (``FN`` nodes, ``LP`` loops, ``VI`` vertex info);
* the update types ``T_ONE`` .. ``T_CONNECT`` (paper types 1-4 and the three closures);
* the layout of a proposal row (``PR``, ``PR_ROWS`` x ``PR_COLS``, columns ``COL_*``);
* the counter slots of ``Front.C`` (``C_*``), the front's statuses and the run's results.

and the two kernels every policy provides, called by the advancing loop through
``propose`` and ``commit`` below:

* ``propose(front, n, PR, buf, relax, W, X) -> count`` fills ``PR[:count]`` with proposal
  rows for reference node ``n``, best first (``COL_SCORE`` descending); ``relax`` is the
  threshold level 0-2, ``buf`` an int64 scratch for ``grid_query``, ``W`` the policy's
  arrays (its weights) and ``X`` its per-region scratch;
* ``commit(front, n, PR, best, W, X)``: the guard accepted row ``best``, about to be applied
  (a policy's own counters and records live here).

The engine never names a policy: ``register_kernels`` gives each pair a stable integer id
and the loop is compiled once per id (``engine.advance``), the id resolving to the kernels
at compile time (numba ``overload``), so the compiled loop caches on disk per policy.
"""
from __future__ import annotations

import os
import zlib
from collections import namedtuple

from numba import types
from numba.core.errors import TypingError
from numba.extending import overload

Front = namedtuple("Front", ["P", "VI", "FN", "FANG", "LP", "Q", "HK", "HV", "GH", "GE", "GP",
                             "GI", "C", "MARK", "SG", "SGP"])
Front.__doc__ = """The front of one region (``engine.front.new_front``): arrays shared by the kernels.

P (points, 2) vertex coordinates; VI (points, 2) vertex info (``BFLAG``, ``NQUAD``);
FN (nodes, 7) front nodes (``V`` .. ``PAR``); FANG (nodes,) inner angle at each node;
LP (loops, 3) loops (``L_COUNT``, ``L_HEAD``, ``L_ALIVE``); Q (quads, 4) the quads made;
HK, HV the candidate heap (keys; node and stamp); GH, GE, GP, GI the spatial grid of front
edges (cell heads; entries (next, node, stamp); lo x, lo y, 1 / cell, cell; nx, ny);
C the counters (``C_*``); MARK (nodes,) query marks; SG, SGP the size field and its
parameters (lo x, lo y, 1 / cell, cell, grading, max size)."""

# ---------------------------------------------------------------- the front's tables
V, PREV, NEXT, LOOP, ALIVE, STAMP, PAR = 0, 1, 2, 3, 4, 5, 6    # columns of FN
L_COUNT, L_HEAD, L_ALIVE = 0, 1, 2                                # columns of LP
BFLAG, NQUAD = 0, 1                                               # columns of VI

# ---------------------------------------------------------------- update types
T_ONE, T_RIGHT, T_LEFT, T_TWO, T_SNAP, T_BRIDGE, T_CONNECT = 1, 2, 3, 4, 5, 6, 7
TYPE_NAMES = {1: "type1", 2: "type2", 3: "type3", 4: "type4", 5: "snap", 6: "bridge",
              7: "split", 8: "close"}
"""``mesh.info["types"]`` keys; 8 counts the loops of four edges closed by their quad."""

# ---------------------------------------------------------------- proposal rows
PR_ROWS = 48
PR_COLS = 10
COL_TYPE = 0    # update type (T_*)
COL_SCORE = 1   # score, rows sorted best first
COL_X1 = 2      # first new vertex (types 1, 4; type 5's q position)
COL_Y1 = 3
COL_X2 = 4      # second new vertex (type 4)
COL_Y2 = 5
COL_NODE = 6    # the front node q of types 5-7
COL_K = 7       # chain edges of type 7
COL_SRC = 8     # who proposed the row: SRC_RULES or SRC_NET (the learned policy's networks)
SRC_RULES, SRC_NET = 0.0, 1.0

# ---------------------------------------------------------------- counters (slots of Front.C)
C_SIZE = 64
C_NP, C_NN, C_NL, C_NQ, C_NH, C_NE, C_MARK, C_STATUS, C_ALIVE_LOOPS = range(9)   # the front's
C_STEPS = 9
C_FB_NEXT = 10      # best proposal rejected by the guard, a lower-ranked one used
C_FB_REJECT = 11    # reference vertex rejected (nothing valid and good enough)
C_FB_RELAX1 = 12    # step taken with relaxed quality threshold
C_FB_RELAX2 = 13    # step taken accepting any valid quad
C_FB_SPLIT = 14     # front split / merge by a chain (Theorem 1)
C_FB_RULES = 15     # the accepted row came from the rules inside a learned policy (its commit)
C_POPS = 16         # candidates examined by the current run (``max_pops``)
C_TYPES = 20        # C[C_TYPES + t] counts update type t (1..7); C_TYPES + 8 closures
C_RESULT = 40

FALLBACK_SLOTS = {"next_proposal": C_FB_NEXT, "vertex_rejected": C_FB_REJECT,
                  "relaxed_quality": C_FB_RELAX1, "any_valid": C_FB_RELAX2,
                  "front_split": C_FB_SPLIT, "rules_fallback": C_FB_RULES}
"""``mesh.info["fallbacks"]`` keys counted by the engine (``step_bound`` from the result)."""

# ---------------------------------------------------------------- statuses and results
STATUS_OK, STATUS_OVERFLOW, STATUS_GRID_FULL = 0, 1, 2          # C[C_STATUS]
RESULT_DONE, RESULT_STUCK, RESULT_STEPS, RESULT_OVERFLOW, RESULT_PAUSED = 0, 1, 2, 3, 4
"""C[C_RESULT]: every loop closed; no candidate can advance; a bound hit; a capacity
overflowed; paused for the callback (``advance(callback=...)``), to be resumed."""


# ---------------------------------------------------------------- the policy kernels, by id
_KERNELS: dict[int, tuple] = {}


def _stamp(fn) -> str:
    """module.qualname and the (mtime, size) of the source file of a numba kernel."""
    py = getattr(fn, "py_func", fn)
    try:
        st = os.stat(py.__code__.co_filename)
        stamp = f"{st.st_mtime_ns}:{st.st_size}"
    except OSError:
        stamp = ""
    return f"{py.__module__}.{py.__qualname__}@{stamp}"


def register_kernels(propose_kernel, commit_kernel) -> int:
    """The id of a (propose, commit) pair of numba kernels, registered for the loop.

    The id is a CRC-32 of the kernels' names and source-file stamps: the same in every process
    (the compiled loop's disk cache is keyed by it), and a new one when a kernel's file changes
    (numba's cache would not see the change: it checks only the loop's own file).
    """
    kid = zlib.crc32((_stamp(propose_kernel) + "|" + _stamp(commit_kernel)).encode())
    _KERNELS[kid] = (propose_kernel, commit_kernel)
    return kid


def _kernel(kernel, which):
    if not isinstance(kernel, types.IntegerLiteral) or kernel.literal_value not in _KERNELS:
        raise TypingError(f"no policy kernel registered as {kernel}")
    return _KERNELS[kernel.literal_value][which]


def propose(kernel, S, n, PR, buf, relax, W, X):
    """The propose kernel registered as ``kernel`` (a compile-time constant; numba only)."""
    raise NotImplementedError("a numba-only dispatch: call the policy's kernel directly")


def commit(kernel, S, n, PR, best, W, X):
    """The commit kernel registered as ``kernel`` (a compile-time constant; numba only)."""
    raise NotImplementedError("a numba-only dispatch: call the policy's kernel directly")


@overload(propose, inline="always")
def _propose(kernel, S, n, PR, buf, relax, W, X):
    fn = _kernel(kernel, 0)

    def impl(kernel, S, n, PR, buf, relax, W, X):
        return fn(S, n, PR, buf, relax, W, X)
    return impl


@overload(commit, inline="always")
def _commit(kernel, S, n, PR, best, W, X):
    fn = _kernel(kernel, 1)

    def impl(kernel, S, n, PR, best, W, X):
        fn(S, n, PR, best, W, X)
    return impl
