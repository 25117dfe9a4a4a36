"""Benchmark suites and runner: valid, deterministic domains; a smoke run of each subcommand.

The full held-out suite is never meshed here (it takes minutes); see `quadfront bench quality`.
"""

from __future__ import annotations

import json
import re
from itertools import combinations

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

import quadfront as qf
from quadfront.bench.commands import main
from quadfront.bench.runner import run_cases, summarize
from quadfront.bench.suites import (
    Case,
    heldout,
    heldout_names,
    random_polygon,
    small_domain,
    speed_domain,
    tiny_domain,
)
from quadfront.domain import Domain, load, min_corner_angle


@pytest.fixture(scope="module")
def cases() -> list[Case]:
    return heldout()


def _edges(ring: np.ndarray) -> set[frozenset[tuple[float, float]]]:
    pts = [(float(x), float(y)) for x, y in ring]
    return {frozenset((pts[i], pts[(i + 1) % len(pts)])) for i in range(len(pts))}


def _length(edges: set[frozenset[tuple[float, float]]]) -> float:
    return sum(float(np.hypot(*np.subtract(*tuple(e)))) for e in edges)


def test_heldout_is_varied_and_sized(cases: list[Case]) -> None:
    assert 30 <= len(cases) <= 40
    assert len({c.name for c in cases}) == len(cases)
    tags = {t for c in cases for t in c.tags}
    for wanted in ("slot", "acute", "star", "channel", "coastline", "multi-region", "exterior",
                   "glyph", "random", "annulus", "gear", "circle", "scaled", "offset"):
        assert wanted in tags, wanted
    spans = [max(np.subtract(c.domain.bounds[2:], c.domain.bounds[:2])) for c in cases]
    assert min(spans) < 1e-2 and max(spans) > 1e4
    for c in cases:
        estimate = c.domain.area / c.size**2
        assert 300 <= estimate <= 5000, (c.name, estimate)
    assert sum(min_corner_angle(c.domain) < 1.0 for c in cases) >= 2  # sub-degree slivers


def test_heldout_domains_are_clean_and_valid(cases: list[Case]) -> None:
    for c in cases:
        assert isinstance(c.domain, Domain)
        again = load([[ring for ring in region.rings] for region in c.domain.regions])
        assert len(again.regions) == len(c.domain.regions), c.name
        assert again.n_vertices == c.domain.n_vertices, c.name
        for region in c.domain.regions:
            assert shapely.is_valid(region.to_shapely()), c.name


def test_shared_curves_have_bitwise_identical_vertices(cases: list[Case]) -> None:
    multi = [c for c in cases if len(c.domain.regions) > 1 and "glyph" not in c.tags]
    assert len(multi) >= 3
    for c in multi:
        regions = c.domain.regions
        shapes = [r.to_shapely() for r in regions]
        touching = 0
        for i, j in combinations(range(len(regions)), 2):
            assert shapes[i].intersection(shapes[j]).area < 1e-12 * c.domain.area, c.name
            common = shapes[i].boundary.intersection(shapes[j].boundary).length
            if common == 0:
                continue
            touching += 1
            edges_i = set().union(*(_edges(r) for r in regions[i].rings))
            edges_j = set().union(*(_edges(r) for r in regions[j].rings))
            assert _length(edges_i & edges_j) == pytest.approx(common, rel=1e-9), (c.name, i, j)
        assert touching >= len(regions) - 1, c.name


def test_heldout_is_deterministic(cases: list[Case]) -> None:
    again = heldout()
    assert [c.name for c in again] == [c.name for c in cases]
    for a, b in zip(cases, again):
        assert a.size == b.size and a.tags == b.tags
        for ra, rb in zip(a.domain.regions, b.domain.regions):
            assert all(np.array_equal(x, y) for x, y in zip(ra.rings, rb.rings, strict=True))
    probe = ["l_shape", "random_n20", "coastline"]
    same_seed = {c.name: c for c in heldout(names=probe)}
    other_seed = {c.name: c for c in heldout(seed=7, names=probe)}
    by_name = {c.name: c for c in cases}

    def exterior(c: Case) -> np.ndarray:
        return c.domain.regions[0].exterior

    for name in probe:  # a subset is built exactly as in the full set
        assert np.array_equal(exterior(same_seed[name]), exterior(by_name[name]))
    assert np.array_equal(exterior(other_seed["l_shape"]), exterior(by_name["l_shape"]))
    for name in ("random_n20", "coastline"):
        assert not np.array_equal(exterior(other_seed[name]), exterior(by_name[name]))


def test_names_are_cheap_and_match() -> None:
    names = heldout_names()
    assert names == [c.name for c in heldout(names=names[:2])] + names[2:]
    with pytest.raises(ValueError, match="no_such_case"):
        heldout(names=["no_such_case"])


@pytest.mark.parametrize("n", [4, 10, 30])
def test_random_polygon_is_simple_in_unit_square(n: int) -> None:
    ring = random_polygon(np.random.default_rng(n), n)
    assert ring.shape == (n, 2)
    assert ((ring >= 0) & (ring <= 1)).all()
    assert Polygon(ring).is_valid
    assert np.array_equal(ring, random_polygon(np.random.default_rng(n), n))


def test_speed_and_small_domains() -> None:
    for target in (1000, 100_000):
        domain, size = speed_domain(target)
        assert domain.area / size**2 == pytest.approx(target / 1.07, rel=1e-6)
    domain, size = small_domain()
    assert 500 < domain.area / size**2 < 2000
    domain, size = tiny_domain()
    assert domain.area / size**2 < 100


def test_summary_counts() -> None:
    def rec(name: str, angle: float, valid: bool, sj: float, ep: float) -> dict:
        return {"name": name, "min_angle": angle, "valid": valid, "sj_worst": sj,
                "sj_mean": 0.9, "ep_frac": ep, "quads": 10, "time_s": 0.1, "steps": 10,
                "fallbacks": {"next_proposal": 1}}

    s = summarize([rec("a", 90, True, 0.5, 0.1), rec("b", 10, True, 0.01, 0.2),
                   rec("c", 45, True, 0.2, 0.0), rec("d", 60, False, 0.0, 0.5)])
    assert (s["valid"], s["total"]) == (3, 4)
    assert s["sj_worst_smooth"] == 0.2
    assert (s["smooth_sj_ok"], s["smooth_cases"]) == (1, 3)
    assert s["ep_frac_max"] == 0.2
    assert s["fallbacks"] == {"next_proposal": 4} and s["steps"] == 40
    assert s["failed"] == ["d"]


def test_failures_are_reported_not_raised() -> None:
    domain, _ = tiny_domain()
    bad = Case("absurd_size", domain, -1.0)
    [r] = run_cases([bad], jobs=0)
    assert not r["valid"] and "SizeError" in r["error"]


def test_a_case_past_its_timeout_is_killed_and_reported() -> None:
    domain, size = speed_domain(2_000_000)
    [r] = run_cases([Case("huge", domain, size)], jobs=1, timeout=0.5)
    assert not r["valid"] and "timed out" in r["error"]


def test_quality_smoke(tmp_path, capsys) -> None:
    out = tmp_path / "q.json"
    assert main(["quality", "--limit", "3", "--jobs", "1", "--quiet", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert re.search(r"\bvalid 3/3\b", text), text
    assert "guard fallbacks" in text
    data = json.loads(out.read_text())
    assert [c["name"] for c in data["cases"]] == heldout_names()[:3]
    assert data["summary"]["total"] == 3


@pytest.mark.parametrize("flag", ["--gmsh", "--gmsh-seeds"])
def test_quality_side_by_side_with_gmsh(flag: str, capsys) -> None:
    pytest.importorskip("gmsh")
    assert main(["quality", "--only", "l_shape,sector_25deg", flag, "--jobs", "2",
                 "--quiet"]) == 0
    text = capsys.readouterr().out
    assert re.search(r"quadfront: valid 2/2\b", text), text
    assert re.search(r"gmsh \(subdivision.*\): valid \d+/2", text)
    assert "g_sj_worst" in text


def test_quality_with_a_weights_file(tmp_path, capsys, learned) -> None:
    from quadfront.policy.net import default_path

    rl, out = default_path("rl"), tmp_path / "q.json"
    assert main(["quality", "--only", "l_shape", "--policy", "sl", "--weights", str(rl),
                 "--jobs", "1", "--quiet", "--json", str(out)]) == 0
    assert str(rl) in capsys.readouterr().out
    [case] = json.loads(out.read_text())["cases"]
    ref = qf.mesh(heldout(names=["l_shape"])[0].domain, case["size"], policy="rl")
    sl = qf.mesh(heldout(names=["l_shape"])[0].domain, case["size"], policy="sl")
    learned(ref, qf.mesh(heldout(names=["l_shape"])[0].domain, case["size"], policy="rules"))
    learned(sl)
    assert len(ref.quads) != len(sl.quads)                      # so the counts tell them apart
    assert case["valid"] and case["quads"] == len(ref.quads)    # the file's networks meshed it
    assert case["fallbacks"]["rules_fallback"] <= 0.5 * case["steps"]
    assert main(["quality", "--only", "l_shape", "--weights", str(rl), "--jobs", "0"]) == 2
    assert "needs --policy sl or rl" in capsys.readouterr().err


def test_quality_unknown_case(capsys) -> None:
    assert main(["quality", "--only", "no_such_case", "--jobs", "0"]) == 2
    assert "no_such_case" in capsys.readouterr().err


def test_speed_smoke(capsys) -> None:
    assert main(["speed", "--quads", "1000"]) == 0
    text = capsys.readouterr().out
    assert re.search(r"quadfront\s+\d+", text)
    assert "quads/s" in text


def test_speed_heldout_meshes_each_case_and_totals_both_meshers(capsys, tmp_path) -> None:
    from quadfront.bench.gmsh_peer import gmsh_available

    out = tmp_path / "speed.json"
    assert main(["speed", "--heldout", "--only", "l_shape,u_shape", "--refine", "1,4",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    data = json.loads(out.read_text())
    cases = data["cases"]
    assert [(c["case"], c["refine"]) for c in cases] == [
        ("l_shape", 1.0), ("u_shape", 1.0), ("l_shape", 4.0), ("u_shape", 4.0)]
    assert all(c["qf_valid"] and c["qf_quads"] > 0 and c["qf_s"] > 0 for c in cases)
    # refine 4: about four times the quads of the same case at its own size
    assert 3.0 < cases[2]["qf_quads"] / cases[0]["qf_quads"] < 5.0
    total = data["totals"]["all"]
    assert total["qf_quads"] == sum(c["qf_quads"] for c in cases)
    assert total["qf_rate"] == pytest.approx(total["qf_quads"] / total["qf_s"])
    assert "quadfront valid 4/4" in text
    if gmsh_available():
        assert all(c["gmsh_quads"] > 0 for c in cases)
        assert total["ratio"] == pytest.approx(total["qf_rate"] / total["gmsh_rate"])
        assert re.search(r"ratio quadfront/gmsh \d+\.\d\dx", text)


def test_layers_runner_reports_validity_and_targets(capsys):
    from quadfront.bench.commands import main

    assert main(["layers", "--layers", "2"]) == 0
    out = capsys.readouterr().out
    assert "valid 5/5" in out
    assert "height and growth on target" in out


def test_micro_prints_the_time_and_budget_of_each_benchmark(capsys) -> None:
    assert main(["micro", "--only", "quality_250k,smooth_100k", "--repeat", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ["benchmark", "best", "s"]
    rows = {line.split()[0]: line.split()[1:3] for line in lines[1:]}
    assert set(rows) == {"quality_250k", "smooth_100k"}
    assert all(float(best) > 0 and float(budget) > 0 for best, budget in rows.values())
    assert main(["micro", "--only", "nosuch"]) == 2
    assert "nosuch" in capsys.readouterr().err
