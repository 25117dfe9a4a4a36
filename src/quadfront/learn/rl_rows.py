"""What RL fine-tunes on (``train_rl``): rows for pi_a .. pi_d from the learned policy's own
decisions (``decision_rows``), from replayed kept meshes (``replay_entry``), or credited by a
local reward (``local_reward``, ``credited_rows``); and the top-K ``Store`` of kept meshes.
"""
from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np


def decision_rows(decisions: Sequence[np.ndarray],
                  frame: tuple[np.ndarray, float] = (np.zeros(2), 1.0)) -> dict[str, np.ndarray]:
    """Rows for pi_a .. pi_d from the learned policy's decision log (``learned.Recording``).

    ``p_a`` .. ``p_d`` are the reference vertices, mapped out of the engine's coordinates by
    ``frame`` (``domain.unit_frame``) into the domain's.
    """
    from ..policy.state import STATE_DIM

    r = np.concatenate(decisions) if decisions else np.zeros((0, 8 + STATE_DIM))
    x = r[:, 8:].astype(np.float32)
    p = r[:, 6:8] * frame[1] + frame[0]
    label = r[:, 1].astype(np.int8)
    a, b = r[:, 0] == 0, r[:, 0] == 1
    c, d = b & (label == 0), b & (label == 3)
    return {"x_a": x[a], "y_a": label[a], "p_a": p[a], "x_b": x[b], "y_b": label[b], "p_b": p[b],
            "x_c": x[c], "y_c": r[c, 2:4].astype(np.float32), "p_c": p[c],
            "x_d": x[d], "y_d": r[d, 2:6].astype(np.float32), "p_d": p[d]}


def local_reward(points: np.ndarray, quads: np.ndarray, xy: np.ndarray,
                 radius: float) -> np.ndarray:
    """The rewards of eqs. 11-12 restricted to a disc about each point of ``xy``.

    Mean squareness R^s of the quads whose centroid is within ``radius``, times one minus
    the EP fraction of the interior vertices within it; NaN where no quad is that close.
    """
    from ..quality import per_quad_rs
    from ..topology import boundary_vertex_mask, valence

    rs = per_quad_rs(points, quads)
    cen = points[quads].mean(axis=1)
    val = valence(quads, len(points))
    inner = (val > 0) & ~boundary_vertex_mask(quads, len(points))
    vp, vep = points[inner], (val[inner] != 4).astype(float)
    out = np.full(len(xy), np.nan)
    r2 = radius * radius
    for i in range(0, len(xy), 256):
        q = xy[i:i + 256]
        near_q = ((q[:, None, :] - cen[None]) ** 2).sum(-1) < r2
        near_v = ((q[:, None, :] - vp[None]) ** 2).sum(-1) < r2
        nq, nv = near_q.sum(1), near_v.sum(1)
        mean_rs = (near_q * rs).sum(1) / np.maximum(nq, 1)
        ep = (near_v * vep).sum(1) / np.maximum(nv, 1)
        out[i:i + 256] = np.where(nq > 0, mean_rs * (1.0 - ep), np.nan)
    return out


def credited_rows(rec: dict, base: dict, radius: float, margin: float) -> dict[str, np.ndarray]:
    """The decisions of episode ``rec`` whose neighbourhood in its final mesh scores better
    (``local_reward`` above ``margin`` more) than the same place in ``base``'s mesh (the
    noise-free mesh of the same networks): ``--credit local``."""
    m, b, rows = rec["mesh"], base["mesh"], rec["rows"]
    out = {}
    for k in ("a", "b", "c", "d"):
        p = rows[f"p_{k}"]
        adv = local_reward(m["points"], m["quads"], p, radius) \
            - local_reward(b["points"], b["quads"], p, radius)
        keep = np.nan_to_num(adv, nan=-1.0) > margin
        for f in ("x", "y", "p"):
            out[f"{f}_{k}"] = rows[f"{f}_{k}"][keep]
    return out


def replay_entry(job: tuple) -> dict[str, np.ndarray]:
    """Rows for pi_a .. pi_d from a kept mesh (its ``mesh`` arrays), with a quality floor."""
    from .teacher import TeacherMesh
    from .replay import replay_mesh

    entry, floor = job
    t = TeacherMesh(info={}, **entry["mesh"])
    rows, _ = replay_mesh(t, floor)
    return rows


# ---------------------------------------------------------------- the store


class Store:
    """Per domain, the ``k`` best meshes by R_fin that beat the domain's best when made."""

    def __init__(self, k: int) -> None:
        self.k = k
        self.best: dict[int, float] = {}       # best R_fin so far per domain (the baseline first)
        self.entries: dict[int, list[dict]] = {}

    def offer(self, rec: dict) -> bool:
        d = rec["dom"]
        if not rec.get("valid") or rec["r_fin"] <= self.best.get(d, -np.inf):
            return False
        self.best[d] = rec["r_fin"]
        lst = self.entries.setdefault(d, [])
        lst.append(rec)
        lst.sort(key=lambda e: -e["r_fin"])
        del lst[self.k:]
        return True

    def all(self) -> list[dict]:
        return [e for d in sorted(self.entries) for e in self.entries[d]]

    def save(self, folder: Path) -> None:
        from .teacher import TeacherMesh

        tmp = folder.with_name(folder.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        index = {"k": self.k, "best": {str(d): v for d, v in self.best.items()}, "entries": []}
        for i, e in enumerate(self.all()):
            TeacherMesh(info={}, **e["mesh"]).save(tmp / f"{i:05d}.npz")
            if "rows" in e:
                np.savez(tmp / f"{i:05d}-rows.npz", **e["rows"])
            index["entries"].append({key: v for key, v in e.items() if key not in ("mesh", "rows")}
                                    | {"file": f"{i:05d}.npz"})
        (tmp / "index.json").write_text(json.dumps(index))
        shutil.rmtree(folder, ignore_errors=True)
        tmp.rename(folder)

    @classmethod
    def load(cls, folder: Path) -> Store:
        from .teacher import TeacherMesh

        index = json.loads((folder / "index.json").read_text())
        s = cls(index["k"])
        s.best = {int(d): v for d, v in index["best"].items()}
        for e in index["entries"]:
            rows = folder / e["file"].replace(".npz", "-rows.npz")
            if rows.exists():
                with np.load(rows) as z:
                    e["rows"] = {k: z[k] for k in z.files}
            t = TeacherMesh.load(folder / e.pop("file"))
            e["mesh"] = {"points": t.points, "quads": t.quads, "region": t.region,
                         "n_seeds": t.n_seeds, "loops": t.loops, "seed_size": t.seed_size,
                         "size": t.size}
            s.entries.setdefault(e["dom"], []).append(e)
        return s


# ---------------------------------------------------------------- the loop
