"""Gmsh as peer and teacher: quad meshes of a quadfront Domain through the Gmsh API.

Gmsh is GPL and an optional dependency: it is imported only inside functions
here. Blossom is used only through Gmsh (its licence allows nothing else).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from quadfront.domain import Domain, unit_frame
from quadfront.errors import OptionError, QuadfrontError, SizeError
from quadfront.geometry import cell_areas

ROUTES = ("subdivision", "recombine", "quasi")
SMOOTHING_STEPS = 5

# Gmsh mesh size per requested element size. Subdivision splits every element
# in four at the end, halving its edges; the quasi-structured pipeline ends with
# the same split (measured: at 2 * size both give boundary edges ~size).
_SIZE_FACTOR = {"subdivision": 2.0, "recombine": 1.0, "quasi": 2.0}

_ROUTE_OPTIONS = {
    "subdivision": {
        "Mesh.Algorithm": 8,
        "Mesh.RecombineAll": 1,
        "Mesh.RecombinationAlgorithm": 1,
        "Mesh.SubdivisionAlgorithm": 1,
    },
    "recombine": {
        "Mesh.Algorithm": 8,
        "Mesh.RecombineAll": 1,
        "Mesh.RecombinationAlgorithm": 1,
        "Mesh.SubdivisionAlgorithm": 0,
    },
    "quasi": {"Mesh.Algorithm": 11, "Mesh.RecombineAll": 0, "Mesh.SubdivisionAlgorithm": 0},
}

_QUAD, _TRIANGLE = 3, 2  # Gmsh element types


class GmshError(QuadfrontError):
    """Gmsh failed (its message is kept), or its mesh misses what the caller asked for."""


class SeedsLike(Protocol):
    """What gmsh_quad_mesh needs of quadfront.seeding.Seeds (``corner`` is optional)."""

    points: np.ndarray
    loops: list[list[np.ndarray]]


@dataclass
class _Geometry:
    """Plain-array Gmsh input: points and, per region, loops of point ids (exterior first)."""

    points: np.ndarray  # (k, 2) in domain units
    loop_ids: np.ndarray  # all loops' point ids, concatenated
    loop_mid: np.ndarray  # per loop edge: id of the seed the edge skips, or -1
    loop_len: np.ndarray  # (L,) edges per loop
    loop_region: np.ndarray  # (L,) region of each loop; a region's first loop is its exterior
    size: np.ndarray  # (k,) Gmsh mesh size at each point
    size_max: float  # Mesh.MeshSizeMax
    fixed: bool  # one element per edge (seeds) instead of Gmsh's own discretisation

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {
            "points": self.points,
            "loop_ids": self.loop_ids,
            "loop_mid": self.loop_mid,
            "loop_len": self.loop_len,
            "loop_region": self.loop_region,
            "size": self.size,
            "size_max": np.float64(self.size_max),
            "fixed": np.bool_(self.fixed),
        }

    @classmethod
    def from_arrays(cls, a: Any) -> _Geometry:
        return cls(
            points=a["points"],
            loop_ids=a["loop_ids"],
            loop_mid=a["loop_mid"],
            loop_len=a["loop_len"],
            loop_region=a["loop_region"],
            size=a["size"],
            size_max=float(a["size_max"]),
            fixed=bool(a["fixed"]),
        )


def gmsh_available() -> bool:
    """True when the gmsh Python module (and its library) can be imported."""
    try:
        import gmsh  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


def gmsh_quad_mesh(
    domain: Domain,
    size: float,
    *,
    route: str = "subdivision",
    seeds: SeedsLike | None = None,
    timeout: float | None = None,
    threads: int = 1,
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Mesh ``domain`` with Gmsh; return ``(points (n, 2), quads (m, 4) CCW, info)``.

    Routes: ``"subdivision"`` (Frontal-Delaunay for quads, Blossom, then
    subdivision into all quads), ``"recombine"`` (the same without subdivision;
    triangles may remain), ``"quasi"`` (quasi-structured quads, Algorithm 11).
    Subdivision halves every edge, so the subdivision and quasi routes give
    Gmsh the mesh size ``2 * size`` to end with elements of about ``size``
    (measured: mean quad edge ~0.85 ``size``, ~1.4 area / ``size**2`` quads).

    Every vertex of the domain is a geometry point, and regions share Gmsh
    points and lines wherever their vertices coincide bitwise, so the mesh is
    conformal across shared curves. Domain vertices keep their exact input
    coordinates.

    With ``seeds`` (a quadfront ``Seeds``; ``domain`` then only checks the
    region count and ``size`` only caps the interior size) the boundary is
    fixed to the seeds, and ``points[:len(seeds.points)]`` are
    ``seeds.points`` exactly, in order. Route ``"recombine"``: every seed
    edge is one Gmsh line with one element; Blossom may leave triangles. Route
    ``"subdivision"``: every other seed (corners kept) is a geometry point,
    each pair of seed edges one line with one element; subdivision splits it at
    its midpoint and that node is moved onto the skipped seed. This needs an
    even number of edges per loop and between corners. Route ``"quasi"``
    cannot take seeds.

    ``timeout`` (seconds, wall clock) runs Gmsh in a child process that is
    killed when time runs out (``TimeoutError``); without it Gmsh runs in this
    process. A Gmsh session already open in this process is reused (its
    options are changed) and only the model added here is removed.

    Cells are oriented per region, not per cell, so an inverted Gmsh cell stays
    inverted. ``info``: ``time_s`` (Gmsh meshing only, including recombination
    and subdivision), ``route``, ``triangles`` (count left), ``all_quad``,
    ``gmsh_version``, ``mesh_size`` (the Gmsh size for ``size``), ``region``
    (region of each quad), ``triangle_cells`` ((t, 3) indices into ``points``).
    """
    if route not in ROUTES:
        raise OptionError(f"unknown gmsh route {route!r}; choose one of {', '.join(ROUTES)}")
    if not (np.isfinite(size) and size > 0):
        raise SizeError(f"element size must be a positive number, got {size!r}")
    if int(threads) != threads or threads < 1:
        raise OptionError(f"threads must be a positive integer, got {threads!r}")
    if timeout is not None and not timeout > 0:
        raise OptionError(f"timeout must be positive seconds or None, got {timeout!r}")
    mesh_size = _SIZE_FACTOR[route] * float(size)
    if seeds is None:
        geometry = _domain_geometry(domain, mesh_size)
    else:
        geometry = _seeds_geometry(domain, seeds, route, mesh_size)

    if timeout is None:
        raw = _mesh_geometry(geometry, route, int(threads))
    else:
        raw = _mesh_in_subprocess(geometry, route, int(threads), float(timeout))

    points = raw["points"]
    quads, quad_region = raw["quads"], raw["quad_region"]
    triangles, triangle_region = raw["triangles"], raw["triangle_region"]
    if seeds is not None:
        points, quads, triangles = _seeds_first(geometry, raw, np.asarray(seeds.points))
    quads = _orient_by_region(points, quads, quad_region)
    triangles = _orient_by_region(points, triangles, triangle_region)
    info = {
        "time_s": float(raw["time_s"]),
        "route": route,
        "triangles": len(triangles),
        "all_quad": len(triangles) == 0,
        "gmsh_version": str(raw["gmsh_version"]),
        "mesh_size": mesh_size,
        "region": quad_region.astype(np.int32),
        "triangle_cells": triangles,
    }
    return points, quads, info


def _domain_geometry(domain: Domain, mesh_size: float) -> _Geometry:
    """Gmsh input from the domain's rings, one point per distinct vertex coordinate."""
    index: dict[tuple[float, float], int] = {}
    loops, regions = [], []
    for r, region in enumerate(domain.regions):
        for ring in (region.exterior, *region.holes):
            ring = np.asarray(ring, dtype=np.float64)
            ids = [index.setdefault((float(x), float(y)), len(index)) for x, y in ring]
            loops.append(np.asarray(ids, dtype=np.int64))
            regions.append(r)
    points = np.array(list(index), dtype=np.float64).reshape(-1, 2)
    loop_ids = np.concatenate(loops)
    return _Geometry(
        points=points,
        loop_ids=loop_ids,
        loop_mid=np.full(len(loop_ids), -1, dtype=np.int64),
        loop_len=np.array([len(ids) for ids in loops], dtype=np.int64),
        loop_region=np.asarray(regions, dtype=np.int64),
        size=np.full(len(points), mesh_size),
        size_max=mesh_size,
        fixed=False,
    )


def _seeds_geometry(domain: Domain, seeds: SeedsLike, route: str, mesh_size: float) -> _Geometry:
    """Gmsh input fixed to the seeds: all of them (recombine) or every other one (subdivision)."""
    if route == "quasi":
        raise OptionError("seeds= works with the 'recombine' and 'subdivision' routes, not 'quasi'")
    if len(seeds.loops) != len(domain.regions):
        raise OptionError(
            f"seeds have loops for {len(seeds.loops)} regions, the domain has {len(domain.regions)}"
        )
    points = np.asarray(seeds.points, dtype=np.float64)
    corner = getattr(seeds, "corner", None)
    loops, mids, regions = [], [], []
    for r, region_loops in enumerate(seeds.loops):
        for j, ids in enumerate(region_loops):
            ids = np.asarray(ids, dtype=np.int64)
            if route == "recombine":
                loops.append(ids)
                mids.append(np.full(len(ids), -1, dtype=np.int64))
            else:
                kept, skipped = _every_other_seed(ids, corner, r, j, points)
                loops.append(kept)
                mids.append(skipped)
            regions.append(r)
    loop_ids = np.concatenate(loops)
    size = np.full(len(points), np.inf)
    for ids in loops:
        edge = np.linalg.norm(points[np.roll(ids, -1)] - points[ids], axis=1)
        np.minimum.at(size, ids, 0.5 * (edge + np.roll(edge, 1)))
    size[~np.isfinite(size)] = mesh_size
    return _Geometry(
        points=points,
        loop_ids=loop_ids,
        loop_mid=np.concatenate(mids),
        loop_len=np.array([len(ids) for ids in loops], dtype=np.int64),
        loop_region=np.asarray(regions, dtype=np.int64),
        size=size,
        size_max=mesh_size,
        fixed=True,
    )


def _every_other_seed(
    ids: np.ndarray, corner: np.ndarray | None, region: int, loop: int, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Split a seed loop into kept seeds and the seed each coarse edge skips.

    The phase keeps the corners (they all share one parity when every chain
    between corners is even); a loop without corners keeps its smallest id, so
    a loop shared whole by two regions is coarsened the same way on both sides.
    """
    n = len(ids)
    if n % 2:
        raise OptionError(
            f"seed loop {loop} of region {region} has {n} edges; the subdivision route "
            "needs an even count (use route='recombine')"
        )
    if n < 6:
        raise OptionError(
            f"seed loop {loop} of region {region} has {n} edges; the subdivision route "
            "needs at least 6 (use route='recombine')"
        )
    at_corner = np.flatnonzero(np.asarray(corner)[ids]) if corner is not None else np.empty(0)
    if len(at_corner):
        if len(set(at_corner % 2)) > 1:
            x, y = points[ids[at_corner[0]]]
            raise OptionError(
                f"seed loop {loop} of region {region} has an odd chain between corners "
                f"(near ({x:.6g}, {y:.6g})); use route='recombine'"
            )
        phase = int(at_corner[0] % 2)
    else:
        phase = int(np.argmin(ids) % 2)
    kept = ids[phase::2]
    skipped = ids[(np.arange(phase + 1, n + phase + 1, 2)) % n]
    return kept, skipped


def _orient_by_region(points: np.ndarray, cells: np.ndarray, region: np.ndarray) -> np.ndarray:
    """Reverse the cells of every region whose total signed area is negative."""
    if len(cells) == 0:
        return cells
    total = np.bincount(region, weights=cell_areas(points, cells))
    flip = total[region] < 0
    out = cells.copy()
    out[flip] = out[flip, ::-1]
    return out


def _seeds_first(
    geometry: _Geometry, raw: dict[str, np.ndarray], seed_points: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Renumber nodes so the seeds come first, in order, at their exact coordinates."""
    n_seeds = len(seed_points)
    seed_node = np.full(n_seeds, -1, dtype=np.int64)
    kept = np.unique(geometry.loop_ids)
    seed_node[kept] = raw["point_node"][kept]
    skips = geometry.loop_mid >= 0
    seed_node[geometry.loop_mid[skips]] = raw["edge_mid"][skips]
    missing = np.flatnonzero(seed_node < 0)
    if len(missing):
        x, y = seed_points[missing[0]]
        raise GmshError(
            f"{len(missing)} seeds are not mesh nodes, e.g. seed {missing[0]} at ({x:.6g}, {y:.6g})"
        )
    if len(np.unique(seed_node)) != n_seeds:
        raise GmshError("two seeds map to the same gmsh node")
    n = len(raw["points"])
    order = np.concatenate([seed_node, np.setdiff1d(np.arange(n), seed_node)])
    new_index = np.empty(n, dtype=np.int64)
    new_index[order] = np.arange(n)
    points = raw["points"][order]
    points[:n_seeds] = seed_points
    return points, new_index[raw["quads"]], new_index[raw["triangles"]]


def _import_gmsh() -> Any:
    try:
        import gmsh
    except (ImportError, OSError) as exc:
        raise ModuleNotFoundError(
            "gmsh is not installed (it is optional): pip install 'quadfront[bench]'"
        ) from exc
    return gmsh


def _mesh_geometry(geometry: _Geometry, route: str, threads: int) -> dict[str, np.ndarray]:
    """Mesh in this process; return plain arrays (node indices compact, 0-based)."""
    gmsh = _import_gmsh()
    owner = not gmsh.isInitialized()
    if owner:
        gmsh.initialize(readConfigFiles=False, interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("quadfront_peer")
    try:
        return _run_gmsh(gmsh, geometry, route, threads)
    except QuadfrontError:
        raise
    except Exception as exc:  # the gmsh API raises bare Exception
        raise GmshError(f"gmsh failed: {exc}") from exc
    finally:
        if owner:
            gmsh.finalize()
        else:
            gmsh.model.remove()


def _run_gmsh(gmsh: Any, geometry: _Geometry, route: str, threads: int) -> dict[str, np.ndarray]:
    # Gmsh works in the unit box: its tolerances are absolute, input may be offset or tiny.
    center, scale = unit_frame((*geometry.points.min(axis=0), *geometry.points.max(axis=0)))
    scale = scale or 1.0
    unit = (geometry.points - center) / scale

    point_tag, edge_line, surfaces = _build_geometry(gmsh, geometry, unit, scale)
    options = {
        "General.NumThreads": threads,
        "Mesh.MaxNumThreads2D": threads,
        "Mesh.Optimize": 1,
        "Mesh.Smoothing": SMOOTHING_STEPS,
        "Mesh.MeshSizeFromCurvature": 0,
        "Mesh.MeshSizeMax": geometry.size_max / scale,
        **_ROUTE_OPTIONS[route],
    }
    for name, value in options.items():
        gmsh.option.setNumber(name, value)

    t0 = time.perf_counter()
    gmsh.model.mesh.generate(2)
    time_s = time.perf_counter() - t0

    return _read_mesh(gmsh, geometry, point_tag, edge_line, surfaces, center, scale, time_s)


def _build_geometry(gmsh: Any, geometry: _Geometry, unit: np.ndarray, scale: float
                    ) -> tuple[dict[int, int], np.ndarray, list[int]]:
    """The seeded loops as Gmsh points, lines and plane surfaces (one per region), in the
    unit box; returns the point tags by seed, each loop edge's line tag, the surfaces."""
    geo = gmsh.model.geo
    point_tag: dict[int, int] = {}

    def point(i: int) -> int:
        if i not in point_tag:
            point_tag[i] = geo.addPoint(unit[i, 0], unit[i, 1], 0.0, geometry.size[i] / scale)
        return point_tag[i]

    lines: dict[tuple[int, int, int], tuple[int, int]] = {}
    edge_line = np.empty(len(geometry.loop_ids), dtype=np.int64)
    region_loops: dict[int, list[int]] = {}
    start = 0
    for n, r in zip(geometry.loop_len.tolist(), geometry.loop_region.tolist()):
        ids = geometry.loop_ids[start : start + n].tolist()
        mids = geometry.loop_mid[start : start + n].tolist()
        curve = []
        for k in range(n):
            a, b = ids[k], ids[(k + 1) % n]
            key = (min(a, b), max(a, b), mids[k])
            if key not in lines:
                lines[key] = (geo.addLine(point(a), point(b)), a)
            tag, first = lines[key]
            curve.append(tag if first == a else -tag)
        edge_line[start : start + n] = np.abs(curve)
        region_loops.setdefault(r, []).append(geo.addCurveLoop(curve))
        start += n
    surfaces = [geo.addPlaneSurface(region_loops[r]) for r in sorted(region_loops)]
    geo.synchronize()
    if geometry.fixed:
        for tag, _ in lines.values():
            gmsh.model.mesh.setTransfiniteCurve(tag, 2)

    return point_tag, edge_line, surfaces


def _read_mesh(gmsh: Any, geometry: _Geometry, point_tag: dict[int, int], edge_line: np.ndarray,
               surfaces: list[int], center: np.ndarray, scale: float, time_s: float
               ) -> dict[str, np.ndarray]:
    """Gmsh's 2D mesh back in the domain's coordinates, seeds exact, as plain arrays."""
    node_tags, xyz, _ = gmsh.model.mesh.getNodes()
    order = np.argsort(node_tags)
    node_tags, xyz = node_tags[order], xyz.reshape(-1, 3)[order, :2]
    cells: dict[int, list[np.ndarray]] = {_QUAD: [], _TRIANGLE: []}
    cell_region: dict[int, list[np.ndarray]] = {_QUAD: [], _TRIANGLE: []}
    for r, surface in enumerate(surfaces):
        types, _, nodes = gmsh.model.mesh.getElements(2, surface)
        for etype, enodes in zip(types.tolist(), nodes):
            if etype not in cells:
                raise GmshError(f"gmsh made elements of type {etype} in region {r}")
            width = 4 if etype == _QUAD else 3
            cells[etype].append(np.asarray(enodes, dtype=np.uint64).reshape(-1, width))
            cell_region[etype].append(np.full(len(enodes) // width, r, dtype=np.int64))

    def stack(etype: int, width: int) -> tuple[np.ndarray, np.ndarray]:
        if not cells[etype]:
            return np.empty((0, width), dtype=np.uint64), np.empty(0, dtype=np.int64)
        return np.concatenate(cells[etype]), np.concatenate(cell_region[etype])

    quad_tags, quad_region = stack(_QUAD, 4)
    tri_tags, tri_region = stack(_TRIANGLE, 3)
    used = np.unique(np.concatenate([quad_tags.ravel(), tri_tags.ravel()]))
    if len(used) == 0:
        raise GmshError("gmsh made no 2D elements")

    def compact(tags: np.ndarray) -> np.ndarray:
        """Compact index of each node tag, -1 for a node no cell uses."""
        tags = np.asarray(tags, dtype=np.uint64)
        pos = np.minimum(np.searchsorted(used, tags), len(used) - 1)
        return np.where(used[pos] == tags, pos, -1).astype(np.int64)

    points = xyz[np.searchsorted(node_tags, used)] * scale + center
    point_node = np.full(len(geometry.points), -1, dtype=np.int64)
    for i, tag in point_tag.items():
        point_node[i] = compact(gmsh.model.mesh.getNodes(0, tag)[0][:1])[0]
    exact = point_node >= 0
    points[point_node[exact]] = geometry.points[exact]
    edge_mid = np.full(len(geometry.loop_ids), -1, dtype=np.int64)
    for k in np.flatnonzero(geometry.loop_mid >= 0):
        inner = gmsh.model.mesh.getNodes(1, int(edge_line[k]), includeBoundary=False)[0]
        if len(inner) == 1:
            edge_mid[k] = compact(inner)[0]
    return {
        "points": points,
        "quads": compact(quad_tags.ravel()).reshape(-1, 4),
        "quad_region": quad_region,
        "triangles": compact(tri_tags.ravel()).reshape(-1, 3),
        "triangle_region": tri_region,
        "point_node": point_node,
        "edge_mid": edge_mid,
        "time_s": np.float64(time_s),
        "gmsh_version": np.str_(gmsh.__version__),
    }


_CHILD = (
    "import sys; sys.path.insert(0, sys.argv[3]); "
    "from quadfront.bench.gmsh_peer import _subprocess_main; "
    "_subprocess_main(sys.argv[1], sys.argv[2])"
)


def _mesh_in_subprocess(
    geometry: _Geometry, route: str, threads: int, timeout: float
) -> dict[str, np.ndarray]:
    """Mesh in a child Python process, killed after ``timeout`` seconds."""
    package_root = str(Path(__file__).resolve().parents[2])
    with tempfile.TemporaryDirectory(prefix="quadfront-gmsh-") as tmp:
        src, dst = Path(tmp, "in.npz"), Path(tmp, "out.npz")
        np.savez(src, route=np.str_(route), threads=np.int64(threads), **geometry.to_arrays())
        proc = subprocess.Popen(
            [sys.executable, "-c", _CHILD, str(src), str(dst), package_root],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        try:
            _, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise TimeoutError(f"gmsh did not finish within {timeout:g} s") from None
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        if proc.returncode != 0:
            lines = err.decode(errors="replace").strip().splitlines()
            reason = lines[-1] if lines else f"exit code {proc.returncode}"
            raise GmshError(f"gmsh child process failed: {reason}")
        with np.load(dst, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}


def _subprocess_main(src: str, dst: str) -> None:
    """Child side of _mesh_in_subprocess: geometry from ``src``, arrays to ``dst``."""
    with np.load(src, allow_pickle=False) as data:
        geometry = _Geometry.from_arrays(data)
        route, threads = str(data["route"]), int(data["threads"])
    np.savez(dst, **_mesh_geometry(geometry, route, threads))
