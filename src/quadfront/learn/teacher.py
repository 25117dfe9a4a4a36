"""Teacher meshes on disk (``TeacherMesh``) and the worker pool of the training commands.

Shared by the dataset command (``data.py``), the replay (``replay.py``) and the RL trainer.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class TeacherMesh:
    """A teacher mesh fixed to quadfront's seeds: ``points[:n_seeds]`` are the seeds, in order."""

    points: np.ndarray        # (n, 2)
    quads: np.ndarray         # (m, 4) CCW
    region: np.ndarray        # (m,)
    n_seeds: int
    loops: list[list[np.ndarray]]   # per region: exterior CCW, holes CW (seed ids)
    seed_size: np.ndarray     # (n_seeds,) s(i)
    size: float
    info: dict

    def save(self, path: Path) -> None:
        flat = [lp for rl in self.loops for lp in rl]
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(
            tmp, points=self.points, quads=self.quads, region=self.region,
            n_seeds=np.int64(self.n_seeds), loop_ids=np.concatenate(flat),
            loop_len=np.array([len(lp) for lp in flat], np.int64),
            loop_region=np.array([r for r, rl in enumerate(self.loops) for _ in rl], np.int64),
            seed_size=self.seed_size, size=np.float64(self.size),
            info=np.str_(json.dumps(self.info)))
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> TeacherMesh:
        with np.load(path, allow_pickle=False) as z:
            ids, ln, lr = z["loop_ids"], z["loop_len"], z["loop_region"]
            loops: list[list[np.ndarray]] = [[] for _ in range(int(lr.max()) + 1)]
            k = 0
            for n, r in zip(ln.tolist(), lr.tolist()):
                loops[r].append(ids[k:k + n].copy())
                k += n
            return cls(points=z["points"], quads=z["quads"], region=z["region"],
                       n_seeds=int(z["n_seeds"]), loops=loops, seed_size=z["seed_size"],
                       size=float(z["size"]), info=json.loads(str(z["info"])))



def parallel(fn, jobs: list, workers: int, desc: str) -> list:
    """``fn`` over ``jobs``: in this process (``workers`` <= 1) or a spawned pool, with a progress
    bar ``desc``; results in job order."""
    from quadfront.progress import bar

    if workers <= 1:
        return [fn(j) for j in bar(jobs, desc=desc, unit="dom")]
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    with ctx.Pool(workers) as pool:
        return list(bar(pool.imap(fn, jobs, chunksize=1), total=len(jobs), desc=desc,
                        unit="dom"))
