"""One large domain meshed on several workers: ``quadfront.parallel.mesh(domain, workers=N)``,
``quadfront mesh BIG --workers N`` (or ``--scheduler tcp://HOST:PORT``).

1. **Cut.** The domain's regions (cut where they touch themselves, and around the fine spots of
   a size field, as ``quadfront.mesh`` cuts them) are cut into ``parts`` parts of balanced
   estimated work by straight lines (``quadfront._partition``: recursive bisection, lines moved
   off holes and off small angles with the boundary).
2. **Seed once.** All pieces are seeded together: a cut line is a curve two pieces share, so
   both sides get the same seeds (one id each), exactly as regions that share curves.
3. **Mesh on workers.** Each part's pieces are meshed by the engine and post-processed
   (smoothing, repatches, clean-up, max-min passes) in a task on the executor of
   ``quadfront.batch`` (a ``dask.distributed`` ``LocalCluster`` of ``workers`` processes, an
   existing cluster, or a process pool without dask); the seeds never move, as in one process.
4. **Stitch.** The parts' meshes are joined on the seed ids: the vertices of a cut are the same
   seeds on both sides (their coordinates checked equal, bitwise), so the mesh is conformal
   without any search. Then the boundary tags, boundary layers and the validation of
   ``quadfront.mesh`` run on the whole mesh, against the input domain.

``Mesh.info["parallel"]`` reports the parts (estimated and made quads, seconds on the worker)
and the seams: the cut vertices, how many of those inside the domain are extraordinary
(not four quads), and the scaled Jacobian (worst, mean) of the quads that touch a cut.
Embedded constraints are refused (mesh them with ``workers=1``).
"""
from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import SimpleNamespace
from typing import Any

import numpy as np

from . import domain as _domain
from .errors import MeshingError, OptionError
from .fidelity import Tolerance, input_segments, project
from .layers import add_layers_to_mesh, check_layer_options
from .meshing import (DEFAULT_POLICY, Mesh, _boundary, _check_options, _info, _mesh_regions,
                      _place_split_vertices, _refused, policy_weights)
from .policy import REPATCH_POLICY
from .quality import per_quad_scaled_jacobian
from .seeding import seed
from .sizing import DEFAULT_ELEMENTS_PER_TURN, DEFAULT_GRADATION, Sizing, resolve
from .sizing.bands import cut as cut_bands
from ._touching import boundary_tags, chord_edges
from ._touching import split as split_touching

__all__ = ["FORKSERVER_WORKERS", "MIN_PART_QUADS", "mesh", "mesh_part", "report_part", "seams",
           "stitch_reasons", "summary"]

MIN_PART_QUADS = 1000
"""Without ``parts``, a domain is cut into at most one part per this many estimated quads."""
FORKSERVER_WORKERS = True
"""A local cluster's worker processes come from a fork server with quadfront imported (see
``_local_processes``); False spawns fresh interpreters (dask's default)."""


def mesh(domain: Any, size: Any = None, *, workers: int = 2, scheduler: str | None = None,
         parts: int | None = None, policy: str = DEFAULT_POLICY, smooth: bool = True,
         cleanup: bool | str = True, max_elements: int = 5_000_000,
         validate: bool | str = True,
         boundary_tolerance: Any = None, keep_vertices: bool = False, embed: Any = None,
         elements_per_turn: float = DEFAULT_ELEMENTS_PER_TURN,
         gradation: float = DEFAULT_GRADATION, weights: Any = None, boundary_layers: int = 0,
         bl_thickness: float | None = None, bl_growth: float = 1.2, bl_on: str = "holes",
         on_part: Callable[[dict], None] | None = None, callback: Any = None,
         hold_size: bool = False) -> Mesh:
    """``quadfront.mesh``'s mesh of ``domain``, made as ``parts`` parts (default: ``workers``,
    at most one per ``MIN_PART_QUADS`` estimated quads) on ``workers`` local worker processes,
    or on the dask cluster at ``scheduler`` ("tcp://HOST:PORT"), and stitched (see the module docstring). The options are those of
    ``quadfront.mesh``; ``on_part(record)`` is called as each part is done. ``callback`` (the
    advancing loop's progress) runs in the workers and is not forwarded.

    ``validate``: True or "full" checks the stitched mesh with ``Mesh.validate`` in this
    process, as ``quadfront.mesh`` does; "parts" runs the same validator on each part's mesh
    against its own pieces on the workers, then checks the stitch here (``stitch_reasons``:
    every cut edge in one quad of each side, the area); False checks nothing. With boundary
    layers (added after stitching) "parts" is "full"."""
    from .batch import executor
    from .improve import pipeline

    del callback  # the fronts advance in other processes
    _check_options(policy, max_elements)
    cleanup = pipeline.cleanup_kind(cleanup, layers=bool(boundary_layers))
    policy_weights(policy, weights)  # refuse a bad policy or weights file before the cluster
    check_layer_options(boundary_layers, bl_thickness, bl_growth, bl_on)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise OptionError(f"workers must be a whole number of at least 1, got {workers!r}")
    if validate not in (True, False, "full", "parts"):
        raise OptionError(f"validate must be True, False, 'full' or 'parts', got {validate!r}")
    if validate == "parts" and boundary_layers:
        validate = "full"
    n_parts = int(parts if parts is not None else workers)
    if n_parts < 1:
        raise OptionError(f"parts must be at least 1, got {parts!r}")
    dom = _domain.load(domain)
    if dom.constraints or embed is not None:
        raise OptionError("parallel meshing does not take embedded constraints: mesh this "
                          "domain in one process (--workers 1)")
    t0 = time.perf_counter()
    sizing = resolve(size, dom, elements_per_turn=elements_per_turn, gradation=gradation,
                     hold_size=hold_size)
    tolerance = Tolerance.parse(boundary_tolerance)
    center, scale = _domain.unit_frame(dom.bounds)
    if parts is None:  # small domains are not worth cutting (each cut costs a seam)
        estimate = sum(sizing.count(r.to_shapely(), k) for k, r in enumerate(dom.regions))
        n_parts = max(1, min(n_parts, int(estimate // MIN_PART_QUADS)))
    sub, owner, part, cuts, work, core, flat = _cut(dom, sizing, n_parts)
    sub_sizing = sizing.for_pieces(owner, [r.size for r in sub.regions])
    sub_sizing.core, sub_sizing.flat = core, flat
    seeds = seed(sub, sub_sizing, max_elements=max_elements, boundary_tolerance=tolerance,
                 keep_vertices=keep_vertices)
    seeds.boundary_tag = boundary_tags(seeds.boundary_tag, seeds.loops, seeds.points, dom,
                                       owner)
    tasks = _tasks(seeds, sub_sizing, part, center, scale, dict(
        policy=policy, weights=weights, smooth=smooth, cleanup=cleanup, domain=dom,
        tolerance=tolerance, size=sizing.size), sub if validate == "parts" else None)
    t_cut = time.perf_counter() - t0
    results: dict[int, dict] = {}
    with _local_processes(scheduler), executor(workers, scheduler) as imap:
        t_start = time.perf_counter()
        for res in imap(mesh_part, tasks):
            results[res["part"]] = res
            if on_part is not None:
                on_part(res)
        t_workers = time.perf_counter() - t_start
    t_stitch = time.perf_counter()
    points, quads, region, parent_edge, facts = _stitch(seeds, tasks, results)
    internal = chord_edges(seeds.loops, owner)
    bedges, btags = _boundary(quads, seeds, parent_edge, internal)
    seam = seams(points, quads, seeds, part)
    region = owner[region]
    layer_info = None
    if boundary_layers:
        points, quads, region, bedges, btags, layer_info = add_layers_to_mesh(
            points, quads, region, bedges, btags, boundary_layers,
            bl_thickness if bl_thickness is not None else sizing.size / 10.0, bl_growth, bl_on,
            on_boundary=lambda xy, s=input_segments(dom): project(xy, s))
    info = _info(policy, sizing.size, time.perf_counter() - t0, facts.fallbacks, facts.types,
                 facts)
    if not sizing.uniform:
        info["size_min"] = sizing.h_min
    from .validate import boundary_distance

    info.update(boundary_tolerance=str(tolerance), cleanup=cleanup,
                boundary_distance=boundary_distance(points, quads, dom))
    if layer_info is not None:
        info.update(layer_info)
    info["parallel"] = {
        "workers": scheduler or int(workers), "parts": len(tasks), "pieces": len(sub.regions),
        "cuts": [{"axis": "xy"[c.axis], "at": c.at, "score": round(float(c.score), 3),
                  "imbalance": round(float(c.imbalance), 4)} for c in cuts],
        "part_quads_estimated": [round(w) for w in work],
        "part_quads": [int(len(results[p]["quads"])) for p in range(len(tasks))],
        "part_seconds": [round(results[p]["seconds"], 3) for p in range(len(tasks))],
        "part_cpu_seconds": [round(results[p]["cpu_seconds"], 3) for p in range(len(tasks))],
        "cut_seed_s": round(t_cut, 3), "workers_s": round(t_workers, 3),
        "stitch_s": round(time.perf_counter() - t_stitch, 3), **seam}
    m = Mesh(points=points, quads=quads.astype(np.int64), region=region, boundary_edges=bedges,
             boundary_tag=btags, info=info, domain=dom, seeds=seeds)
    if validate:
        t_check = time.perf_counter()
        if validate == "parts":
            reasons = [f"part {p}: {r}" for p in range(len(tasks)) for r in results[p]["reasons"]]
            reasons += stitch_reasons(points, quads, seeds, part)
        else:
            reasons = m.validate()
        info["parallel"]["validate"] = "parts" if validate == "parts" else "full"
        info["parallel"]["validate_s"] = round(time.perf_counter() - t_check, 3)
        if reasons and policy != "rules":  # as quadfront.mesh: the rules mesh stands in
            m = mesh(domain, sizing.field or size, workers=workers, scheduler=scheduler,
                     parts=parts, policy="rules", smooth=smooth, cleanup=cleanup,
                     max_elements=max_elements, boundary_tolerance=tolerance,
                     keep_vertices=keep_vertices, elements_per_turn=elements_per_turn,
                     gradation=gradation, boundary_layers=boundary_layers,
                     bl_thickness=bl_thickness, bl_growth=bl_growth, bl_on=bl_on,
                     hold_size=hold_size)
            _refused(m, policy, reasons)
        elif reasons:
            raise MeshingError("the stitched mesh is invalid (please report): "
                               + "; ".join(reasons[:3]))
    return m


@contextmanager
def _local_processes(scheduler: str | None) -> Iterator[None]:
    """A local cluster's workers started by a fork server that has quadfront imported
    (``FORKSERVER_WORKERS``, not on Windows): a fresh interpreter started once per process,
    which forks each worker with the modules loaded (dask's default spawns interpreters that
    import them again, seconds each; forking this process itself could inherit a lock another
    thread holds). dask's log lines as its processes stop at the end are not shown (a task's
    error still reaches the caller as an exception)."""
    import logging
    import sys

    if scheduler is not None or sys.platform.startswith("win") or not FORKSERVER_WORKERS:
        yield
        return
    try:
        import dask
        import distributed  # noqa: F401  (its defaults in dask's config before the set below)
        from distributed.utils import get_mp_context
    except ImportError:  # the process pool of quadfront.batch
        yield
        return
    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    try:
        with dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"}):
            ctx = get_mp_context()  # dask's preload list, set the first time
            ctx.set_forkserver_preload(["distributed", "numpy", "shapely", "numba",
                                        "quadfront.parallel"])
            yield
    finally:
        quiet.setLevel(level)


def _cut(dom, sizing: Sizing, n_parts: int):
    """(pieces Domain, owner region per piece, part per piece, cuts, estimated work per part,
    whether each piece is a fine spot's core, the level curves' vertices: ``sizing.bands``)."""
    from ._partition import partition
    from ._shared_curves import node_across_regions

    pieces, owner = split_touching(dom, sizing.size)
    pieces, owner, core, flat = cut_bands(pieces, owner, sizing.for_pieces(owner))
    ps = sizing.for_pieces(owner, [p.size for p in pieces.regions])
    parted = partition([r.to_shapely() for r in pieces.regions], ps.count, ps.at, n_parts)
    rings, ring_owner = [], []
    for k, poly in enumerate(parted.polygons):
        rings.append(_oriented(np.asarray(poly.exterior.coords)[:-1], True))
        rings += [_oriented(np.asarray(h.coords)[:-1], False) for h in poly.interiors]
        ring_owner += [k] * (1 + len(poly.interiors))
    ring_owner = np.array(ring_owner, np.int64)
    # a cut ending on another part's cut line: its end becomes a vertex of that line's rings
    x0, y0, x1, y1 = dom.bounds
    rings = node_across_regions(rings, ring_owner, 1e-12 * max(x1 - x0, y1 - y0))
    regions = []
    for k, src in enumerate(parted.source):
        own = [r for r, o in zip(rings, ring_owner) if o == k]
        regions.append(_domain.Region(exterior=own[0], holes=tuple(own[1:]),
                                      size=pieces.regions[src].size))
    src = np.array(parted.source, np.int64)
    return (_domain.Domain(regions=tuple(regions)), owner[src],
            np.array(parted.part, np.int64), parted.cuts, parted.work,
            np.asarray(core, bool)[src], flat)


def _oriented(ring: np.ndarray, ccw: bool) -> np.ndarray:
    x, y = ring[:, 0], ring[:, 1]
    area = np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)
    return ring if (area > 0) == ccw else ring[::-1].copy()


def _tasks(seeds, sizing: Sizing, part: np.ndarray, center, scale, common: dict,
           check=None) -> list[dict]:
    """One task per part: its pieces' seeds renumbered locally, their sizing, the options;
    with ``check`` (the Domain of all pieces) what the validator needs of the part: its pieces,
    its corners, the size floor."""
    from .seeding import MIN_SIZE_DIVISOR

    tasks = []
    for p in range(int(part.max()) + 1):
        pieces = np.flatnonzero(part == p)
        loops = [seeds.loops[k] for k in pieces]
        ids = np.unique(np.concatenate([lp for rings in loops for lp in rings]))
        local = np.full(len(seeds.points), -1, np.int64)
        local[ids] = np.arange(len(ids))
        tags = {}
        for rings in loops:
            for lp in rings:
                for a, b in zip(lp.tolist(), np.roll(lp, -1).tolist()):
                    e = (min(a, b), max(a, b))
                    tag = seeds.boundary_tag.get(e)
                    if tag is not None:
                        la, lb = int(local[a]), int(local[b])
                        tags[(min(la, lb), max(la, lb))] = tag
        caps = sizing.region_size[pieces] if len(sizing.region_size) else sizing.region_size
        part_sizing = Sizing(size=sizing.size, elements_per_turn=sizing.elements_per_turn,
                             gradation=sizing.gradation, field=None, region_size=caps,
                             grid=sizing.grid, h_min=sizing.h_min,
                             core=sizing.core[pieces] if len(sizing.core) else sizing.core,
                             hold=sizing.hold)
        to_check = None
        if check is not None:
            floor = (sizing.size if sizing.uniform else sizing.h_min) / MIN_SIZE_DIVISOR
            mine = _domain.Domain(regions=tuple(check.regions[k] for k in pieces.tolist()))
            to_check = dict(domain=mine, min_size=floor,
                            corners=seeds.points[ids][np.asarray(seeds.corner)[ids]])
        tasks.append(dict(common, part=p, pieces=pieces, ids=ids, points=seeds.points[ids],
                          check=to_check,
                          seed_size=np.asarray(seeds.size)[ids],
                          loops=[[local[lp] for lp in rings] for rings in loops],
                          tags=tags, sizing=part_sizing, center=center, scale=scale))
    return tasks


def mesh_part(task: dict) -> dict:
    """Mesh one part (in whatever process runs it): the engine on each of its pieces, then the
    post-processing of ``quadfront.mesh`` with its seeds fixed; local ids, seeds first."""
    from .improve import pipeline

    t0, cpu0 = time.perf_counter(), time.process_time()
    seeds = SimpleNamespace(points=task["points"], size=task["seed_size"], loops=task["loops"],
                            boundary_tag=task["tags"])
    fallbacks: dict[str, int] = {}
    types: dict[str, int] = {}
    bound = policy_weights(task["policy"], task["weights"])
    center, scale = task["center"], task["scale"]
    points, quads, region, parent_edge = _mesh_regions(seeds, center, scale, task["sizing"],
                                                       bound, fallbacks, types)
    if parent_edge:
        _place_split_vertices(points, quads, parent_edge, task["domain"], task["tolerance"],
                              task["size"])
    n = len(seeds.points)
    pm = pipeline.PipelineMesh(points, quads, region, parent_edge, points[:n].copy(), center,
                               scale, fallbacks, policy_weights(REPATCH_POLICY))
    pm.compact()
    if task["smooth"] and len(pm.quads):
        pipeline.run(pm, cleanup=task["cleanup"])
    reasons: list[str] = []
    if task.get("check"):
        from .validate import check

        c = task["check"]
        reasons = check(pm.points, pm.quads, c["domain"], corners=c["corners"],
                        boundary_tolerance=str(task["tolerance"]), min_size=c["min_size"])
    return {"part": task["part"], "reasons": reasons, "seeds": pm.points[:n],
            "points": pm.points[n:],
            "quads": pm.quads, "region": pm.region, "parent_edge": pm.parent_edge,
            "fallbacks": fallbacks, "types": types, "cleanup_edits": pm.cleanup_edits,
            "rs_raised": pm.rs_raised, "seconds": time.perf_counter() - t0,
            "cpu_seconds": time.process_time() - cpu0}


def _stitch(seeds, tasks: list[dict], results: dict[int, dict]):
    """The parts joined on their seed ids: (points, quads, piece per quad, parent_edge, facts
    summed over the parts)."""
    blocks = [seeds.points]
    all_quads, all_region = [], []
    parent_edge: dict = {}
    facts = SimpleNamespace(fallbacks={}, types={}, cleanup_edits={}, rs_raised=0)
    offset = len(seeds.points)
    for task in tasks:
        res = results[task["part"]]
        ids = task["ids"]
        if not np.array_equal(res["seeds"], seeds.points[ids]):
            raise MeshingError(f"part {task['part']} moved its seeds: the cut vertices would "
                               "not match (please report)")
        gid = np.concatenate([ids, offset + np.arange(len(res["points"]))])
        all_quads.append(gid[res["quads"]])
        all_region.append(task["pieces"][res["region"]])
        for (a, b), (c, d) in res["parent_edge"].items():
            ga, gb, gc, gd = (int(gid[v]) for v in (a, b, c, d))
            parent_edge[(min(ga, gb), max(ga, gb))] = (min(gc, gd), max(gc, gd))
        blocks.append(res["points"])
        offset += len(res["points"])
        for key in ("fallbacks", "types", "cleanup_edits"):
            mine = getattr(facts, key)
            for k, v in res[key].items():
                mine[k] = mine.get(k, 0) + v
        facts.rs_raised += res["rs_raised"]
    quads = np.vstack(all_quads) if all_quads else np.zeros((0, 4), np.int64)
    region = np.concatenate(all_region) if all_region else np.zeros(0, np.int64)
    return np.vstack(blocks), quads, region, parent_edge, facts


def seams(points: np.ndarray, quads: np.ndarray, seeds, part: np.ndarray) -> dict:
    """The seams of a stitched mesh: seed edges that pieces of two parts share. Their vertices
    (``seam_vertices``), how many of those inside the domain are extraordinary (not four quads:
    ``seam_eps`` of ``seam_interior``), the quads that touch them (``seam_quads``) and their
    scaled Jacobian (``seam_sj_worst``, ``seam_sj_mean``)."""
    first: dict[tuple[int, int], int] = {}
    verts: set[int] = set()
    for k, rings in enumerate(seeds.loops):
        for lp in rings:
            for a, b in zip(lp.tolist(), np.roll(lp, -1).tolist()):
                e = (min(a, b), max(a, b))
                if e in first and part[first[e]] != part[k]:
                    verts.update(e)
                first.setdefault(e, k)
    v = np.array(sorted(verts), np.int64)
    out = {"seam_vertices": int(len(v)), "seam_interior": 0, "seam_eps": 0, "seam_quads": 0,
           "seam_sj_worst": None, "seam_sj_mean": None}
    if not len(v):
        return out
    from .topology import boundary_vertex_mask

    on_seam = np.zeros(len(points), bool)
    on_seam[v] = True
    interior = on_seam & ~boundary_vertex_mask(quads, len(points))
    around = np.bincount(quads.ravel(), minlength=len(points))
    touching = on_seam[quads].any(axis=1)
    sj = per_quad_scaled_jacobian(points, quads[touching])
    out.update(seam_interior=int(interior.sum()), seam_eps=int((around[interior] != 4).sum()),
               seam_quads=int(touching.sum()), seam_sj_worst=float(sj.min()),
               seam_sj_mean=float(sj.mean()))
    return out


def report_part(rec: dict) -> None:
    """``on_part`` of ``--progress``: each part's quads and seconds on one stderr line."""
    import sys

    print(f"\rpart {rec['part']}: {len(rec['quads'])} quads in {rec['seconds']:.1f} s",
          end="", file=sys.stderr, flush=True)


def summary(par: dict) -> str:
    """``Mesh.info["parallel"]`` in words: parts, workers, the seams' EPs and quality."""
    text = f"{par['parts']} parts on {par['workers']} worker(s)"
    if par["seam_quads"]:
        text += (f", seams: {par['seam_vertices']} cut vertices, {par['seam_eps']} EPs, "
                 f"{par['seam_quads']} quads touching, scaled Jacobian worst "
                 f"{par['seam_sj_worst']:.2f} mean {par['seam_sj_mean']:.2f}")
    return text


def stitch_reasons(points: np.ndarray, quads: np.ndarray, seeds, part: np.ndarray
                   ) -> list[str]:
    """What the stitch of part meshes (each valid for its pieces) may break: every seed edge
    two parts share is an edge of exactly one quad on each side, in opposite directions; the
    seeds are distinct points (the parts cover their pieces, which tile the domain)."""
    reasons = []
    first: dict[tuple[int, int], int] = {}
    seam = []
    for k, rings in enumerate(seeds.loops):
        for lp in rings:
            for a, b in zip(lp.tolist(), np.roll(lp, -1).tolist()):
                e = (min(a, b), max(a, b))
                if e in first and part[first[e]] != part[k]:
                    seam.append(e)
                first.setdefault(e, k)
    if seam:
        s = np.array(seam, np.int64)
        n = len(points)
        on = np.zeros(n, bool)
        on[s.ravel()] = True
        near = quads[on[quads].any(axis=1)]
        keys, counts = np.unique((near * n + np.roll(near, -1, axis=1)).ravel(),
                                 return_counts=True)

        def used(k: np.ndarray) -> np.ndarray:
            pos = np.minimum(np.searchsorted(keys, k), len(keys) - 1)
            return np.where(keys[pos] == k, counts[pos], 0)

        bad = (used(s[:, 0] * n + s[:, 1]) != 1) | (used(s[:, 1] * n + s[:, 0]) != 1)
        if bad.any():
            a, b = s[np.flatnonzero(bad)[0]]
            reasons.append(f"{int(bad.sum())} cut edges not shared by one quad of each side, "
                           f"e.g. ({points[a, 0]:.6g}, {points[a, 1]:.6g})-"
                           f"({points[b, 0]:.6g}, {points[b, 1]:.6g})")
    if len(np.unique(seeds.points, axis=0)) != len(seeds.points):
        reasons.append("two seeds at the same point: the parts would not be joined there")
    return reasons
