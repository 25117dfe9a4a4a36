"""The paper benchmark: its five domains build, validate and are deterministic; the knee's shared
curves are meshed conformally; `quadfront bench paper` runs end to end on coarse sizes.

Every mesh made here is checked with the project's validator (`Mesh.validate()`, or the
command's own records of it). The full benchmark is never run here (minutes); see
`quadfront bench paper`.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon

import quadfront
from quadfront.bench import paper, paper_report, paper_run
from quadfront.bench.gmsh_peer import gmsh_available
from quadfront.bench.commands import main
from quadfront.domain import Domain, load
from quadfront.errors import QuadfrontError
from quadfront.plot import save_png

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
NAMES = ("curve", "cmu_logo", "knee", "airfoil", "lake")


@pytest.fixture(scope="module")
def domains() -> dict[str, Domain]:
    return {spec.name: spec.build() for spec in paper.PAPER_DOMAINS}


def _edges(ring: np.ndarray) -> set[frozenset[tuple[float, float]]]:
    pts = [(float(x), float(y)) for x, y in ring]
    return {frozenset((pts[i], pts[(i + 1) % len(pts)])) for i in range(len(pts))}


def _length(edges: set) -> float:
    return sum(float(np.hypot(*np.subtract(*tuple(e)))) for e in edges)


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    return struct.unpack(">II", data[16:24])


# --------------------------------------------------------------------------- domains


def test_five_domains_in_paper_order(domains: dict[str, Domain]) -> None:
    assert tuple(s.name for s in paper.PAPER_DOMAINS) == NAMES
    assert [s.title for s in paper.PAPER_DOMAINS] == [
        "Curve", "CMU Logo", "Knee Joint", "Air Foil", "Lake Superior"]
    for spec in paper.PAPER_DOMAINS:
        d = domains[spec.name]
        assert isinstance(d, Domain)
        # a few thousand quads at most at the default size (area / size^2 is the bulk)
        assert 300 <= d.area / spec.size**2 <= 5000, spec.name


def test_domains_are_valid_and_survive_a_round_trip(domains: dict[str, Domain]) -> None:
    for name, d in domains.items():
        again = load(d.to_geojson())  # cleaned and validated again by the reader
        assert len(again.regions) == len(d.regions), name
        for a, b in zip(again.regions, d.regions):
            assert len(a.holes) == len(b.holes), name
            assert abs(a.area - b.area) <= 1e-9 * abs(b.area), name
        for region in d.regions:
            assert region.to_shapely().is_valid, name


def test_domains_are_deterministic(domains: dict[str, Domain]) -> None:
    for spec in paper.PAPER_DOMAINS:
        again = spec.build()
        for a, b in zip(again.regions, domains[spec.name].regions):
            assert all(np.array_equal(x, y) for x, y in zip(a.rings, b.rings)), spec.name


def test_curve_is_a_reasonable_paper_polygon(domains: dict[str, Domain]) -> None:
    curve = domains["curve"]
    assert len(curve.regions) == 1 and not curve.regions[0].holes
    assert len(curve.regions[0].exterior) == paper.CURVE_N
    assert paper.curve_is_reasonable(curve)
    # inside the unit square, as the paper draws them
    x0, y0, x1, y1 = curve.bounds
    assert 0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1
    # the acceptance test can fail: a sliver polygon does not pass
    sliver = load([(0, 0), (1, 0), (1, 0.02), (0.5, 0.9), (0.49, 0.011)])
    assert not paper.curve_is_reasonable(sliver)


def test_logo_is_a_box_minus_three_letters(domains: dict[str, Domain]) -> None:
    logo = domains["cmu_logo"]
    assert len(logo.regions) == 1
    region = logo.regions[0]
    assert len(region.exterior) == 4  # the box
    assert len(region.holes) == 3  # C, M, U
    box = Polygon(region.exterior)
    letters = sum(Polygon(h).area for h in region.holes)
    assert abs(box.area - letters - logo.area) < 1e-9
    assert quadfront.domain.min_corner_angle(logo) < 45  # the M's notches


def test_airfoil_has_three_elements_in_a_box(domains: dict[str, Domain]) -> None:
    foil = domains["airfoil"]
    assert len(foil.regions) == 1 and len(foil.regions[0].holes) == 3


def test_lake_has_many_islands_of_very_different_sizes(domains: dict[str, Domain]) -> None:
    lake = domains["lake"]
    assert len(lake.regions) == 1
    region = lake.regions[0]
    assert len(region.holes) >= 10
    areas = sorted(Polygon(h).area for h in region.holes)
    assert areas[-1] / areas[0] > 100
    shore = region.exterior
    step = np.hypot(*(np.roll(shore, -1, axis=0) - shore).T)
    assert np.percentile(step, 95) / np.percentile(step, 5) > 5  # unbalanced digitisation


def test_knee_regions_share_identical_polylines(domains: dict[str, Domain]) -> None:
    knee = domains["knee"]
    assert len(knee.regions) == len(paper.KNEE_REGIONS) == 4
    edges = [_edges(r.exterior) for r in knee.regions]
    shapes = [r.to_shapely() for r in knee.regions]
    adjacent = {(0, 1), (1, 2), (2, 3)}  # femur|fem. cartilage|tib. cartilage|tibia
    for i in range(4):
        for j in range(i + 1, 4):
            common = edges[i] & edges[j]
            touching = shapes[i].boundary.intersection(shapes[j].boundary).length
            if (i, j) in adjacent:
                assert len(common) >= 10, (i, j)
                # every bit of boundary they share is an edge of both rings
                assert abs(_length(common) - touching) < 1e-9, (i, j)
            else:
                assert not common and touching == 0.0, (i, j)
            assert shapes[i].intersection(shapes[j]).area < 1e-12  # no overlap


def test_paper_cases_scale_the_sizes() -> None:
    cases = paper.paper_cases(2.0, names=["knee", "curve"])
    assert [c.name for c in cases] == ["knee", "curve"]
    assert cases[0].size == pytest.approx(2 * paper.paper_domain("knee").size)
    with pytest.raises(ValueError, match="no paper domain"):
        paper.paper_cases(names=["moon"])


# --------------------------------------------------------------------------- meshing


@pytest.fixture(scope="module")
def knee_mesh(domains: dict[str, Domain]) -> quadfront.Mesh:
    spec = paper.paper_domain("knee")
    m = quadfront.mesh(domains["knee"], 2.0 * spec.size, validate=False)
    assert m.validate() == []
    return m


def _region_boundary(m: quadfront.Mesh, r: int) -> set[frozenset[int]]:
    quads = m.quads[m.region == r]
    sides = [frozenset((int(a), int(b))) for q in quads for a, b in zip(q, np.roll(q, -1))]
    count: dict[frozenset[int], int] = {}
    for s in sides:
        count[s] = count.get(s, 0) + 1
    return {s for s, c in count.items() if c == 1}


def test_knee_shared_curves_are_meshed_conformally(domains: dict[str, Domain],
                                                   knee_mesh: quadfront.Mesh) -> None:
    m, knee = knee_mesh, domains["knee"]
    assert sorted(set(m.region.tolist())) == [0, 1, 2, 3]
    shapes = [r.to_shapely() for r in knee.regions]
    bounds = [_region_boundary(m, r) for r in range(4)]
    for i, j in [(0, 1), (1, 2), (2, 3)]:
        common = bounds[i] & bounds[j]
        chords = sum(float(np.linalg.norm(m.points[a] - m.points[b]))
                     for a, b in map(tuple, common))
        curve = shapes[i].boundary.intersection(shapes[j].boundary).length
        # both regions end on the same mesh edges all along the shared curve (chords of it)
        assert 0.97 * curve <= chords <= curve * (1 + 1e-9), (i, j, chords, curve)
        # the same mesh vertices lie on the shared curve, seen from either side
        shared = shapes[i].boundary.intersection(shapes[j].boundary)
        on_curve = [{v for e in bounds[k] for v in e
                     if shared.distance(_point(m.points[v])) < 1e-9} for k in (i, j)]
        assert on_curve[0] == on_curve[1] and len(on_curve[0]) > 10, (i, j)
    for i, j in [(0, 2), (0, 3), (1, 3)]:
        assert not bounds[i] & bounds[j]


def _point(xy: np.ndarray):
    from shapely.geometry import Point

    return Point(float(xy[0]), float(xy[1]))


def test_hardest_windows_find_the_worst_quad_and_an_ep_cluster(knee_mesh) -> None:
    from quadfront.plot import extraordinary_points
    from quadfront.quality import per_quad_scaled_jacobian

    m = knee_mesh
    size = 2.0 * paper.paper_domain("knee").size
    windows = paper_report.hardest_windows(m.points, m.quads, size)
    assert 1 <= len(windows) <= 2
    worst = int(np.argmin(per_quad_scaled_jacobian(m.points, m.quads)))
    (x0, y0, x1, y1), title = windows[0]
    c = m.points[m.quads[worst]].mean(axis=0)
    assert x0 <= c[0] <= x1 and y0 <= c[1] <= y1
    assert "worst quad" in title
    lo, hi = m.points.min(axis=0), m.points.max(axis=0)
    for (a, b, c2, d), _ in windows:
        assert lo[0] - 1e-12 <= a < c2 <= hi[0] + 1e-12 and lo[1] - 1e-12 <= b < d <= hi[1] + 1e-12
    if len(windows) == 2:
        (a, b, c2, d), title2 = windows[1]
        eps = m.points[extraordinary_points(m.points, m.quads)]
        inside = int(((eps[:, 0] >= a) & (eps[:, 0] <= c2) & (eps[:, 1] >= b)
                      & (eps[:, 1] <= d)).sum())
        assert inside >= 3 and title2 == f"densest EP cluster: {inside} EPs"
    # the same places on the mesh moved far away (windows depend on the mesh, not the frame)
    shift = np.array([-40.0, 25.0])
    moved = paper_report.hardest_windows(m.points + shift, m.quads, size)
    assert [t for _, t in moved] == [t for _, t in windows]
    for (w, _), (v, _) in zip(windows, moved):
        assert np.allclose(np.add(w, np.tile(shift, 2)), v, atol=1e-9)
        assert max(abs(0.5 * (a + c2) - 0.5 * (x0 + x1)), abs(0.5 * (b + d) - 0.5 * (y0 + y1))) \
            >= (x1 - x0) - 1e-12


def test_save_png_with_zoom_panels(tmp_path: Path, knee_mesh) -> None:
    m = knee_mesh
    plain = save_png(tmp_path / "plain.png", m.points, m.quads, dpi=40)
    windows = [(-0.6, -0.2, -0.2, 0.2), (0.2, -0.2, 0.6, 0.2)]
    zoomed = save_png(tmp_path / "zoom.png", m.points, m.quads, dpi=40, zooms=windows,
                      zoom_titles=["left", "right"], color="region", region=m.region,
                      highlight=[0], title="knee")
    assert _png_size(plain)[0] == _png_size(zoomed)[0]  # same width, panels beside
    with pytest.raises(QuadfrontError, match="zoom window"):
        save_png(tmp_path / "bad.png", m.points, m.quads, zooms=[(1, 1, 0, 0)])
    with pytest.raises(QuadfrontError, match="highlight"):
        save_png(tmp_path / "bad.png", m.points, m.quads, highlight=[len(m.quads)])
    assert not (tmp_path / "bad.png").exists()


# --------------------------------------------------------------------------- the command


def test_available_policies_say_why_one_is_skipped() -> None:
    ok, skipped = paper_run.available_policies(["rules", "no_such_policy", "rules"])
    assert ok == ["rules"]
    assert skipped == [("no_such_policy", skipped[0][1])]
    assert "not in quadfront.meshing.POLICIES" in skipped[0][1]


def test_comparisons_count_invalid_meshes_honestly() -> None:
    def rec(r_fin: float, valid: bool = True) -> dict:
        return {"r_fin": r_fin, "valid": valid, "route": "subdivision"}

    records = [
        {"domain": "a", "quadfront": {"rules": rec(0.9)}, "gmsh": {"domain": rec(0.8)}},
        {"domain": "b", "quadfront": {"rules": rec(0.9)}, "gmsh": {"domain": rec(1.0)}},
        {"domain": "c", "quadfront": {"rules": rec(0.9, False)}, "gmsh": {"domain": rec(0.1)}},
        {"domain": "d", "quadfront": {"rules": rec(0.2)}, "gmsh": {"domain": rec(0.9, False)}},
    ]
    got = {c["domain"]: (c["ge"], c["note"]) for c in paper_report.comparisons(records)}
    assert got == {"a": (True, None), "b": (False, None),
                   "c": (False, "quadfront mesh not valid"),
                   "d": (True, "gmsh made no valid all-quad mesh")}
    # with rl among the policies, only rl is compared
    records[0]["quadfront"]["rl"] = rec(0.5)
    assert [c["policy"] for c in paper_report.comparisons(records[:1])] == ["rl"]


def test_quick_run_writes_table_json_and_figures(tmp_path: Path, capsys) -> None:
    md, js, figs = tmp_path / "paper.md", tmp_path / "paper.json", tmp_path / "figs"
    code = main(["paper", "--policies", "rules,rl", "--no-gmsh", "--size-factor", "3",
                 "--jobs", "0", "--quiet", "--markdown", str(md), "--json", str(js),
                 "--figures", str(figs)])
    out = capsys.readouterr().out
    assert code == 0, out
    # the shipped rl weights load, so rl runs: a skipped rl is a failure, not an option
    assert paper_run.available_policies(["rl"]) == (["rl"], [])
    assert "skipped" not in out
    payload = json.loads(js.read_text())
    assert [r["domain"] for r in payload["domains"]] == list(NAMES)
    for r in payload["domains"]:
        runs = r["quadfront"]
        assert set(runs) == {"rules", "rl"}, r["domain"]
        for policy, rec in runs.items():
            # the command checked every mesh with Mesh.validate()
            assert rec["valid"] is True and rec["reasons"] == [], (r["domain"], policy)
            assert rec["quads"] > 0 and rec["r_fin"] is not None
        rl = runs["rl"]      # rl's own mesh: the networks proposed most steps, not the rules
        assert rl["fallbacks"]["rules_fallback"] <= 0.5 * sum(rl["type_counts"].values())
        assert not rl["fallbacks"].get("whole_mesh_by_rules")
        assert r["gmsh"] == {}
    assert payload["domains"][3]["quadfront"]["rules"]["layers"]["valid"] is True  # airfoil
    text = md.read_text()
    assert "Mesh Size [Vert\\#, Elem\\#]" in text and "R_fin" in text
    for title in ("Curve", "CMU Logo", "Knee Joint", "Air Foil", "Lake Superior"):
        assert f"**{title}**" in text
    rules_knee = payload["domains"][2]["quadfront"]["rules"]
    assert f"[{rules_knee['vertices']:,}, {rules_knee['quads']:,}]" in text
    assert re.search(r"^knee\s+quadfront rules\s+yes", out, re.MULTILINE)
    for name in NAMES:
        width, height = _png_size(figs / f"{name}.png")
        assert width > 500 and height > 200


def test_bad_options_exit_2(capsys) -> None:
    assert main(["paper", "--domains", "moon", "--no-figures"]) == 2
    assert main(["paper", "--gmsh-routes", "magic", "--no-figures"]) == 2
    assert main(["paper", "--policies", "rules", "--figure-policy", "sl",
                 "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "moon" in err and "magic" in err and "figure-policy" in err


@pytest.mark.skipif(not gmsh_available(), reason="gmsh is not installed")
def test_run_with_gmsh_in_a_worker(tmp_path: Path, capsys) -> None:
    js = tmp_path / "p.json"
    code = main(["paper", "--policies", "rules", "--domains", "curve", "--size-factor", "3",
                 "--gmsh-routes", "subdivision", "--jobs", "1", "--quiet", "--no-figures",
                 "--json", str(js)])
    out = capsys.readouterr().out
    assert code == 0, out
    (rec,) = json.loads(js.read_text())["domains"]
    assert rec["quadfront"]["rules"]["valid"] is True
    assert set(rec["gmsh"]) == {"domain", "seeds"}
    for boundary, g in rec["gmsh"].items():
        assert g["route"] == "subdivision" and g["mesher"] == "gmsh"
        assert g["valid"] is (not g.get("reasons") and not g.get("error")), boundary
        assert g["routes"][0]["route"] == "subdivision"
    assert "R_fin (paper eq. 13) of quadfront >= Gmsh's:" in out
    assert re.search(r"rules: R_fin >= gmsh \(its own boundary\) on [01] of 1 domains", out)
    assert re.search(r"gmsh subdivision @seeds", out)


@pytest.mark.skipif(not gmsh_available(), reason="gmsh is not installed")
def test_when_rl_exists_it_is_the_one_compared_and_drawn(tmp_path: Path, capsys) -> None:
    assert paper_run.available_policies(["rl"]) == (["rl"], [])  # the shipped weights load
    js, figs = tmp_path / "p.json", tmp_path / "figs"
    code = main(["paper", "--policies", "rules,rl", "--domains", "curve", "--size-factor", "3",
                 "--gmsh-routes", "subdivision", "--gmsh-boundary", "seeds", "--jobs", "0",
                 "--quiet", "--json", str(js), "--figures", str(figs)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "skipped" not in out
    payload = json.loads(js.read_text())
    (rec,) = payload["domains"]
    assert rec["quadfront"]["rl"]["valid"] is True and rec["quadfront"]["rl"]["reasons"] == []
    assert [c["policy"] for c in payload["comparisons"]] == ["rl"]
    assert re.search(r"^  curve: rl [\d.]+ >= gmsh on seeds [\d.-]+: (yes|no)", out, re.MULTILINE)
    assert "quadfront rl" in out and (figs / "curve.png").is_file()
    assert paper_report.figure_policy(rec) == "rl"
