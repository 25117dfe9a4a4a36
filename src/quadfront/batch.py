"""Many domains at once: ``quadfront mesh "parts/*.geojson" -o OUTDIR/ [--workers N]``.

Each domain is meshed by one task: read, mesh, validated as always, its mesh (and plot) written
into the output directory under the domain's file name, and a record returned (quads, quality,
time, or the one-line reason it failed). A failure is reported and the batch goes on.

Tasks run on an *executor*: the calling process (``workers=1``), a local ``dask.distributed``
cluster of ``workers`` single-threaded processes (``LocalCluster``), or an existing cluster
given by its scheduler's address (``scheduler="tcp://HOST:PORT"``), so that the same command
scales from a laptop to many machines. Without dask installed, ``workers > 1`` uses a local
process pool (``concurrent.futures``) instead.
"""
from __future__ import annotations

import glob
import os
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import OptionError

__all__ = ["Task", "domains_of", "executor", "mesh_task", "run"]

DOMAIN_SUFFIXES = (".geojson", ".json", ".wkt", ".dxf", ".svg")
"""File types a directory given as the batch's input contributes."""


def is_batch(domain: str, output: str | None) -> bool:
    """Whether ``quadfront mesh DOMAIN -o OUTPUT`` is a batch: DOMAIN a glob pattern or a
    directory, or OUTPUT a directory (ends with a separator or exists as one)."""
    if any(c in domain for c in "*?[") and not domain.lstrip().startswith(("{", "[")):
        return True
    try:
        if Path(domain).is_dir():
            return True
    except OSError:
        return False
    return output is not None and (output.endswith(("/", os.sep)) or Path(output).is_dir())


def domains_of(pattern: str) -> list[Path]:
    """The domain files of a glob pattern or a directory, sorted; OptionError if none."""
    p = Path(pattern)
    if p.is_dir():
        found = sorted(f for f in p.iterdir() if f.suffix.lower() in DOMAIN_SUFFIXES)
    else:
        found = sorted(Path(f) for f in glob.glob(pattern, recursive=True) if Path(f).is_file())
    if not found:
        raise OptionError(f"no domain files match '{pattern}'")
    return found


@dataclass(frozen=True)
class Task:
    """One domain of a batch: where to read it, where its mesh and plot go, how to mesh it."""

    domain: str
    output: str | None
    plot: str | None
    options: dict = field(default_factory=dict)
    color: str | None = None


def mesh_task(task: Task) -> dict[str, Any]:
    """Mesh one domain (in whatever process runs it); a record, never an exception."""
    from .errors import QuadfrontError
    from .meshing import mesh

    rec: dict[str, Any] = {"domain": task.domain, "status": "failed", "error": None}
    t0 = time.perf_counter()
    try:
        m = mesh(task.domain, **task.options)
        written = []
        if task.output:
            from .io import files_written

            written += [str(f) for f in files_written(m.write(task.output))]
        if task.plot:
            written.append(str(m.save_png(task.plot, color=task.color, region=m.region)))
        rep = m.report()
        rec.update(status="meshed", quads=int(rep["quads"]), vertices=int(rep["vertices"]),
                   sj_worst=float(rep["sj_worst"]), sj_mean=float(rep["sj_mean"]),
                   ep_frac=float(rep["ep_frac"]), time_s=float(rep["time_s"]), wrote=written)
    except QuadfrontError as exc:
        rec["error"] = f"{type(exc).__name__}: {str(exc).splitlines()[0]}"
    except Exception as exc:  # noqa: BLE001 - one domain's bug must not stop the batch
        first = (str(exc).splitlines() or [""])[0]
        rec["error"] = f"internal error: {type(exc).__name__}: {first}"
    rec["wall_s"] = time.perf_counter() - t0
    return rec


@contextmanager
def executor(workers: int = 1, scheduler: str | None = None
             ) -> Iterator[Callable[[Callable, Sequence], Iterator]]:
    """``imap(fn, items)`` yielding ``fn(item)`` as each finishes (any order), on the executor
    described in the module docstring; the cluster it starts is closed on exit."""
    if workers < 1:
        raise OptionError(f"--workers must be at least 1, got {workers}")
    if scheduler is None and workers == 1:
        yield lambda fn, items: (fn(x) for x in items)
        return
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        if scheduler is not None:
            raise OptionError("--scheduler needs dask.distributed: "
                              "pip install 'quadfront[parallel]'") from None
        from concurrent.futures import ProcessPoolExecutor, as_completed as done

        with ProcessPoolExecutor(workers) as pool:
            yield lambda fn, items: (f.result() for f in done([pool.submit(fn, x)
                                                                for x in items]))
        return
    if scheduler is not None:
        client = Client(scheduler)
        cluster = None
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        def imap(fn: Callable, items: Sequence) -> Iterator:
            futures = client.map(fn, list(items), pure=False)
            for f in as_completed(futures):
                yield f.result()
        yield imap
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run(tasks: Sequence[Task], *, workers: int = 1, scheduler: str | None = None,
        on_done: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Every task's record, in the order of ``tasks``; ``on_done(record)`` as each finishes."""
    by_domain: dict[str, dict[str, Any]] = {}
    with executor(workers, scheduler) as imap:
        for rec in imap(mesh_task, tasks):
            by_domain[rec["domain"]] = rec
            if on_done is not None:
                on_done(rec)
    return [by_domain[t.domain] for t in tasks]
