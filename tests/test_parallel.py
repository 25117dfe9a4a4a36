"""One domain meshed in parts and stitched (quadfront.parallel, quadfront._partition).

The cluster test starts a 2-worker dask LocalCluster (through the command line); the others
run the parts one after the other in this process (``workers=1, parts=N``): the same cutting,
seeding, part meshing and stitching, without the processes.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from quadfront import OptionError, examples, mesh, parallel
from quadfront._partition import CLEARANCE, MIN_ANGLE, partition
from quadfront.cli import main
from quadfront.domain import load
from quadfront.io import read
from quadfront.topology import boundary_edges
from quadfront.validate import check


def _circle(c, r, n=48):
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)[::-1]  # clockwise: a hole
    return np.stack([c[0] + r * np.cos(t), c[1] + r * np.sin(t)], axis=1)


PLATE = load([[[0, 0], [3, 0], [3, 1.2], [0, 1.2]], _circle((0.8, 0.6), 0.3),
              _circle((2.1, 0.55), 0.25)])


def _no_duplicate_points(points: np.ndarray) -> bool:
    return len(np.unique(points, axis=0)) == len(points)


def test_two_workers_on_a_local_cluster_stitch_a_valid_mesh(tmp_path: Path,
                                                            capsys: pytest.CaptureFixture) -> None:
    src = tmp_path / "plate.geojson"
    src.write_text(json.dumps(PLATE.to_geojson()))
    single = mesh(PLATE, 0.03)  # also compiles the kernels the workers then load
    out = tmp_path / "plate.vtu"
    assert main(["mesh", str(src), "--size", "0.03", "--workers", "2", "-o", str(out),
                 "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    par = rep["parallel"]
    assert par["workers"] == 2 and par["parts"] == 2 and len(par["cuts"]) == 1
    assert min(par["part_quads"]) > 0.3 * rep["quads"]
    points, quads, _ = read(out)
    assert len(quads) == rep["quads"]
    # the project's validator on the stitched mesh, against the input domain
    assert check(points, quads, PLATE, boundary_tolerance="0.05h", min_size=0.03 / 8) == []
    assert _no_duplicate_points(points)  # the cut's vertices were merged, not doubled
    # the cut is interior: every boundary edge lies on the domain's boundary
    be = boundary_edges(quads)
    mid = shapely.points(0.5 * (points[be[:, 0]] + points[be[:, 1]]))
    assert shapely.distance(PLATE.to_shapely().boundary, mid).max() < 1e-3
    assert par["seam_vertices"] > 10 and par["seam_quads"] >= par["seam_interior"]
    assert 0.3 < par["seam_sj_worst"] <= par["seam_sj_mean"] <= 1.0
    assert abs(rep["sj_mean"] - single.quality()["sj_mean"]) < 0.02
    assert rep["boundary_distance"] <= single.info["boundary_distance"] + 1e-9


@pytest.mark.parametrize("validate", [True, "parts"])
def test_parts_in_one_process_are_valid_with_either_validation(validate) -> None:
    m = parallel.mesh(PLATE, 0.05, workers=1, parts=3, validate=validate)
    assert m.validate() == []
    assert _no_duplicate_points(m.points)
    par = m.info["parallel"]
    assert par["parts"] == 3 and len(par["cuts"]) == 2
    assert par["validate"] == ("parts" if validate == "parts" else "full")
    assert sum(par["part_quads"]) == len(m.quads)


def test_regions_and_a_size_field_survive_the_cut() -> None:
    src = examples.path("two_regions")
    field = {"type": "distance", "points": [[0.5, 0.25]], "h_min": 0.006, "h_max": 0.03,
             "dist_min": 0.05, "dist_max": 0.5}
    single = mesh(src, [0.03, field])
    m = parallel.mesh(src, [0.03, field], workers=1, parts=2)
    assert m.validate() == []
    assert m.info["parallel"]["parts"] == 2 and m.info["parallel"]["seam_vertices"] > 0
    # every quad keeps its user region, and each region's quads cover that region
    dom = load(src)
    assert set(np.unique(m.region)) == set(np.unique(single.region))
    for r, reg in enumerate(dom.regions):
        q = m.quads[m.region == r]
        p = m.points[q]
        area = 0.5 * np.abs((p[..., 0] * np.roll(p[..., 1], -1, 1)
                             - np.roll(p[..., 0], -1, 1) * p[..., 1]).sum(axis=1)).sum()
        assert area == pytest.approx(reg.area, rel=2e-3)
    # the fine spot is as fine as in one process
    near = np.hypot(*(m.points - [0.5, 0.25]).T) < 0.05
    near1 = np.hypot(*(single.points - [0.5, 0.25]).T) < 0.05
    assert near.sum() == pytest.approx(near1.sum(), rel=0.35)


def test_hold_size_reaches_the_parts() -> None:
    """The parts' fronts get the option (without it the two meshes would be the same)."""
    import shapely

    plate = shapely.box(0, 0, 40, 20).difference(shapely.Point(10, 10).buffer(7, quad_segs=64))
    plate = plate.difference(shapely.Point(30, 10).buffer(7, quad_segs=64))
    plain = parallel.mesh(plate, 0.5, workers=1, parts=2)
    held = parallel.mesh(plate, 0.5, workers=1, parts=2, hold_size=True)
    assert plain.validate() == [] and held.validate() == []
    assert held.info["parallel"]["parts"] == 2
    assert len(held.quads) != len(plain.quads)


def test_a_finely_traced_disc_is_cut() -> None:
    """The outline's vertices next to where the line crosses it are the crossing curve, not a
    boundary grazing the line (a 256-gon at size 1: vertices 0.5 apart)."""
    import shapely

    disc = shapely.Point(0, 0).buffer(20.0, quad_segs=64)
    m = parallel.mesh(disc, 1.0, workers=1, parts=2)
    assert m.validate() == []
    assert m.info["parallel"]["parts"] == 2
    assert m.info["parallel"]["seam_sj_worst"] > 0.5


def test_the_cut_keeps_clear_of_a_hole_it_would_graze() -> None:
    # balanced at about x = 2: just where the hole's left end is
    dom = load([[[0, 0], [4, 0], [4, 1], [0, 1]], _circle((2.31, 0.5), 0.3, 64)])
    h = 0.02
    poly = dom.regions[0].to_shapely()
    parted = partition([poly], lambda p, k: p.area / h**2,
                       lambda xy, k: np.full(len(xy), h), 2)
    (cut,) = parted.cuts
    assert cut.score >= 1.0 and cut.imbalance <= 0.04
    hole = shapely.Polygon(dom.regions[0].holes[0])
    line = shapely.LineString([(cut.at, -1), (cut.at, 2)])
    if line.intersects(hole):  # through the hole: steeply enough
        off = abs(cut.at - 2.31) / 0.3
        assert math.degrees(math.acos(min(off, 1.0))) >= MIN_ANGLE - 2.0
    else:
        assert line.distance(hole) >= CLEARANCE * h * 0.99
    # both sides of the cut hold the cut's points bitwise
    left = [f for f, p in zip(parted.polygons, parted.part) if p == 0]
    right = [f for f, p in zip(parted.polygons, parted.part) if p == 1]
    on = [{tuple(c) for c in np.asarray(shapely.get_coordinates(f)) if c[0] == cut.at}
          for f in (shapely.union_all(left), shapely.union_all(right))]
    assert on[0] and on[0] == on[1]


def test_what_parallel_meshing_refuses() -> None:
    with pytest.raises(OptionError, match="embedded constraints"):
        parallel.mesh(PLATE, 0.1, workers=1, parts=2, embed=[(1.5, 0.6)])
    with pytest.raises(OptionError, match="workers"):
        parallel.mesh(PLATE, 0.1, workers=0)
    with pytest.raises(OptionError, match="validate"):
        parallel.mesh(PLATE, 0.1, workers=1, validate="some")


def test_the_fork_server_setting_leaves_dask_config_whole() -> None:
    # in a fresh interpreter: dask imported, distributed not yet (as a first parallel mesh)
    import importlib.util
    import subprocess
    import sys

    if importlib.util.find_spec("distributed") is None:
        pytest.skip("dask.distributed is not installed")
    code = ("import dask\n"
            "from quadfront.parallel import _local_processes\n"
            "for _ in range(2):\n"
            "    with _local_processes(None):\n"
            "        assert dask.config.get('distributed.worker.multiprocessing-method') == 'forkserver'\n"
            "    dask.config.get('distributed.comm.require-encryption')\n"
            "print('ok')\n")
    src = str(Path(__file__).resolve().parents[1] / "src")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**__import__("os").environ, "PYTHONPATH": src}, timeout=120)
    assert out.stdout.strip() == "ok", out.stderr[-500:]


def test_an_existing_cluster_meshes_the_parts() -> None:
    distributed = pytest.importorskip("distributed")
    # a cluster of the test's own (threads, no processes: quick to start); --scheduler ADDRESS
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        m = parallel.mesh(PLATE, 0.05, workers=2, scheduler=cluster.scheduler_address,
                          parts=2)
    assert m.validate() == []
    par = m.info["parallel"]
    assert par["workers"] == cluster.scheduler_address and par["parts"] == 2
    assert par["seam_vertices"] > 0
