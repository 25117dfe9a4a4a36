"""Dataset extraction: replay the advancing front over a teacher mesh (paper §3.2, Fig. 5).

The front state is built with *all* teacher points (boundary seeds flagged 1,
interior vertices 0) and the teacher's boundary loops, so a teacher vertex is
addressed by its own id and ``engine.apply_update`` forms exactly the teacher's
quads. Candidates are popped from the engine's heap in its order; at each one:

* the teacher quad on the left of the front edge P0->P1r is (P0, P1r, A, B);
* if it also holds the edge P1l->P0 (B = P1l), the corner at P0 is one quad:
  A = P2r -> type 2, A = P2l -> type 3, A a vertex not on the front -> type 1
  (new vertex A), A elsewhere on the front -> reject (the quad splits the front);
* otherwise, A and B both off the front -> type 4 (new vertices A above P1r,
  B above P0); else reject (it needs front vertices elsewhere: a split, or
  another reference vertex forms it).

Every candidate gives a pi_a row (accept 1 / reject 0); an accepted one gives
a pi_b row (type 1-4 as class 0-3) and, for types 1 and 4, a pi_c / pi_d row:
the teacher's new vertices in ``state.encode_vertex`` coordinates. A rejected
vertex goes to the back of the heap, as in the engine; when a whole round of
candidates is rejected the replay of that region stops (``stuck``).
"""
from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..engine import front as F
from ..engine.advance import REJECT_KEY
from ..engine.front import heap_pop, heap_push
from ..engine.protocol import ALIVE, C_ALIVE_LOOPS, C_NN, L_COUNT, LOOP, NEXT, PREV, STAMP, V
from ..engine.update import apply_update
from ..policy.state import STATE_DIM, STATE_SCHEMA, encode_vertex, state_vector
from ..quality import per_quad_scaled_jacobian
from .teacher import TeacherMesh, parallel

DATASET_SCHEMA = "quadfront-sl-dataset"
DATASET_VERSION = 1
NETS = ("a", "b", "c", "d")
TARGET_DIM = {"a": 0, "b": 0, "c": 2, "d": 4}


class _Rows:
    def __init__(self) -> None:
        self.x = {k: [] for k in NETS}
        self.y = {k: [] for k in NETS}

    def arrays(self) -> dict[str, np.ndarray]:
        out = {}
        for k in NETS:
            n = len(self.x[k])
            out[f"x_{k}"] = np.array(self.x[k], np.float32).reshape(n, STATE_DIM)
            if k in ("a", "b"):
                out[f"y_{k}"] = np.array(self.y[k], np.int8).reshape(n)
            else:
                out[f"y_{k}"] = np.array(self.y[k], np.float32).reshape(n, TARGET_DIM[k])
        return out


def replay_region(points: np.ndarray, quads: np.ndarray, loops: Sequence[np.ndarray],
                  boundary: np.ndarray, seed_size: np.ndarray, size: float,
                  floor: float = 0.0) -> tuple[dict[str, np.ndarray], dict]:
    """Replay one region's teacher mesh; returns (rows by network, stats).

    ``points`` (n, 2) all teacher points; ``quads`` (m, 4) CCW, this region's;
    ``loops`` the region's boundary loops (interior on the left); ``boundary``
    (n,) 1 for boundary vertices; ``seed_size`` (n,) the seed size at boundary
    points (others ignored); ``size`` the element size s_a. Coordinates are
    normalised as ``mesh.mesh`` does (larger bbox side 1) before the replay.
    A step whose teacher quad has a scaled Jacobian below ``floor`` is replayed
    but gives no pi_b / pi_c / pi_d row.
    """
    loops = [np.asarray(lp, np.int64) for lp in loops]
    ids = np.concatenate(loops)
    lo, hi = points[ids].min(0), points[ids].max(0)
    center, scale = 0.5 * (lo + hi), float(max(hi - lo))
    P = (np.asarray(points, float) - center) / scale
    ss = np.full(len(P), size / scale)
    ss[ids] = np.asarray(seed_size, float)[ids] / scale
    cell = 2.0 * float(np.median(ss[ids]))
    quads = np.asarray(quads, np.int64)
    S = F.new_front(P, np.asarray(boundary, np.int64), loops, len(P) + 16,
                          len(quads) + 16, cell, ss, size / scale)
    FN, FANG, LP, C = S.FN, S.FANG, S.LP, S.C
    sj = per_quad_scaled_jacobian(P, quads)
    edge_quad: dict[tuple[int, int], tuple[int, int]] = {}
    for qi, q in enumerate(quads.tolist()):
        for k in range(4):
            edge_quad[(q[k], q[(k + 1) % 4])] = (qi, k)
    used = np.zeros(len(quads), bool)
    onfront = np.zeros(len(P), np.int64)
    np.add.at(onfront, ids, 1)
    bflag = np.asarray(boundary, np.int64)
    rows = _Rows()
    buf = np.empty(4096, np.int64)
    x = np.empty(STATE_DIM)
    progressed = True
    stuck = False
    n_rej = 0
    while C[C_ALIVE_LOOPS] > 0:
        n, stamp, progressed = pop_reference(S, progressed)
        if n < 0:
            stuck = True
            break
        r1, l1 = FN[n, NEXT], FN[n, PREV]
        r2, l2 = FN[r1, NEXT], FN[l1, PREV]
        v0, vr, vl, vr2, vl2 = (int(FN[n, V]), int(FN[r1, V]), int(FN[l1, V]), int(FN[r2, V]),
                                int(FN[l2, V]))
        hit = edge_quad.get((v0, vr))
        if hit is None or used[hit[0]]:
            stuck = True  # the front left the teacher mesh: should not happen
            break
        qi, k = hit
        q = quads[qi]
        a, b = int(q[(k + 2) % 4]), int(q[(k + 3) % 4])
        loop = FN[n, LOOP]
        if LP[loop, L_COUNT] == 4 and FN[r2, NEXT] == l1 and b == vl and a == vr2:
            apply_update(S, n, 2, -1, -1, -1, 0)  # the last quad of the loop
            used[qi] = True
            onfront[[v0, vr, vl, vr2]] -= 1
            progressed = True
            continue
        t = _teacher_type(a, b, vl, vr2, vl2, onfront, bflag)
        state_vector(S, n, x, buf)
        _add_rows(rows, S, n, x, t, a, b, P, sj[qi] >= floor)
        if t == 0:
            n_rej += 1
            heap_push(S, REJECT_KEY + FANG[n], n, stamp)
            continue
        before = [m for m in dict.fromkeys((l2, l1, n, r1, r2)) if FN[m, ALIVE] == 1]
        verts_before = [int(FN[m, V]) for m in before]
        apply_update(S, n, t, a if t in (1, 4) else -1, b if t == 4 else -1, -1, 0)
        used[qi] = True
        progressed = True
        # keep the on-front counts of the touched nodes (kills by the engine included)
        for m, vb in zip(before, verts_before):
            onfront[vb] -= 1
        for m in before:
            if FN[m, ALIVE] == 1:
                onfront[FN[m, V]] += 1
        if t == 4:
            onfront[a] += 1
            onfront[b] += 1
    stats = {"quads": int(len(quads)), "replayed": int(used.sum()), "stuck": bool(stuck),
             "rejected": n_rej}
    return rows.arrays(), stats


def pop_reference(S, progressed: bool) -> tuple[int, int, bool]:
    """The replay's next reference node: (node, stamp, progressed) from the engine's heap. A
    candidate rejected once waits behind the others; when only those are left, every live
    node is queued again, unless the last round placed no quad (then node -1: stuck)."""
    FN = S.FN
    while True:
        key, n, stamp = heap_pop(S)
        if n < 0 or key >= REJECT_KEY:
            if not progressed:
                return -1, 0, False
            progressed = False
            for m in range(S.C[C_NN]):
                if FN[m, ALIVE] == 1:
                    heap_push(S, F.heap_key(S, m), m, FN[m, STAMP])
            continue
        if FN[n, ALIVE] == 1 and FN[n, STAMP] == stamp:
            return n, stamp, progressed


def _teacher_type(a: int, b: int, vl: int, vr2: int, vl2: int, onfront: np.ndarray,
                  bflag: np.ndarray) -> int:
    """The update type (1-4) that makes the teacher quad on the edge P0-P1r, whose two other
    corners are ``a`` (after P1r) and ``b``; 0 when no type makes it from this front."""
    if b == vl:
        if a == vr2:
            return 2
        if a == vl2:
            return 3
        if onfront[a] == 0 and bflag[a] == 0:
            return 1
        return 0
    if onfront[a] == 0 and onfront[b] == 0 and bflag[a] == 0 and bflag[b] == 0 and a != b:
        return 4
    return 0


def _add_rows(rows: "_Rows", S, n: int, x: np.ndarray, t: int, a: int, b: int, P: np.ndarray,
              good: bool) -> None:
    """The rows of one replayed step: pi_a's (accept iff a type makes the teacher quad) and,
    for a ``good`` teacher quad, pi_b's type and pi_c / pi_d's new vertices."""
    rows.x["a"].append(x.copy())
    rows.y["a"].append(1 if t else 0)
    if t == 0 or not good:
        return
    rows.x["b"].append(x.copy())
    rows.y["b"].append(t - 1)
    if t == 1:
        rows.x["c"].append(x.copy())
        rows.y["c"].append(encode_vertex(S, n, P[a, 0], P[a, 1]))
    elif t == 4:
        rows.x["d"].append(x.copy())
        rows.y["d"].append(encode_vertex(S, n, P[a, 0], P[a, 1])
                           + encode_vertex(S, n, P[b, 0], P[b, 1]))


def replay_teacher(path: str | Path, floor: float = 0.0) -> tuple[dict[str, np.ndarray], dict]:
    """Replay every region of a cached teacher mesh (``teacher.TeacherMesh`` file)."""
    return replay_mesh(TeacherMesh.load(Path(path)), floor)


def replay_mesh(t, floor: float = 0.0) -> tuple[dict[str, np.ndarray], dict]:
    """Replay every region of a ``teacher.TeacherMesh`` (a Gmsh teacher or an RL episode's mesh)."""
    boundary = np.zeros(len(t.points), np.int64)
    boundary[: t.n_seeds] = 1
    seed_size = np.zeros(len(t.points))
    seed_size[: t.n_seeds] = t.seed_size
    parts, stats = [], {"quads": 0, "replayed": 0, "stuck_regions": 0, "regions": 0}
    for r, loops in enumerate(t.loops):
        rows, st = replay_region(t.points, t.quads[t.region == r], loops, boundary, seed_size,
                                 t.size, floor)
        parts.append(rows)
        stats["quads"] += st["quads"]
        stats["replayed"] += st["replayed"]
        stats["stuck_regions"] += int(st["stuck"] and st["replayed"] < st["quads"])
        stats["regions"] += 1
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    stats["family"] = t.info.get("family", "")
    return merged, stats


def _replay_job(job: tuple) -> tuple[dict[str, np.ndarray], dict]:
    path, floor = job
    return replay_teacher(path, floor)


def replay_files(paths: Sequence[str], workers: int = 2,
                 floor: float = 0.0) -> tuple[dict[str, np.ndarray], dict]:
    """Replay many teacher files (in parallel); rows concatenated with a ``dom_*`` id per row."""
    results = parallel(_replay_job, [(p, floor) for p in paths], workers, "replay")
    rows: dict[str, list[np.ndarray]] = {}
    quads = replayed = stuck = 0
    for i, (r, st) in enumerate(results):
        for k, v in r.items():
            rows.setdefault(k, []).append(v)
        for k in NETS:
            rows.setdefault(f"dom_{k}", []).append(np.full(len(r[f"x_{k}"]), i, np.int32))
        quads += st["quads"]
        replayed += st["replayed"]
        stuck += st["stuck_regions"]
    out = {k: np.concatenate(v) for k, v in rows.items()}
    stats = {f"rows_{k}": int(len(out[f"x_{k}"])) for k in NETS}
    stats.update({"teacher_quads": quads, "replayed_quads": replayed,
                  "replayed_frac": replayed / max(quads, 1), "stuck_regions": stuck,
                  "accept_frac": float(out["y_a"].mean()) if len(out["y_a"]) else 0.0,
                  "type_counts": np.bincount(out["y_b"].astype(np.int64), minlength=4).tolist()})
    return out, stats


def save_dataset(path: str | Path, rows: dict[str, np.ndarray], summary: dict) -> None:
    """Write rows as a versioned ``.npz`` with a JSON header (no pickles)."""
    header = {"schema": DATASET_SCHEMA, "version": DATASET_VERSION,
              "state_schema": STATE_SCHEMA, "state_dim": STATE_DIM, "summary": summary}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, header=np.str_(json.dumps(header)), **rows)


def load_dataset(path: str | Path) -> tuple[dict[str, np.ndarray], dict]:
    """Read a dataset written by ``save_dataset``; refuses another schema or state layout."""
    with np.load(path, allow_pickle=False) as z:
        header = json.loads(str(z["header"]))
        if (header.get("schema") != DATASET_SCHEMA or header.get("version") != DATASET_VERSION
                or header.get("state_schema") != STATE_SCHEMA
                or header.get("state_dim") != STATE_DIM):
            raise ValueError(
                f"{path}: dataset schema {header.get('schema')} v{header.get('version')} "
                f"(state {header.get('state_schema')}/{header.get('state_dim')}) is not "
                f"{DATASET_SCHEMA} v{DATASET_VERSION} (state {STATE_SCHEMA}/{STATE_DIM}); "
                "remake it with `quadfront train data`")
        return {k: z[k] for k in z.files if k != "header"}, header
