"""Fuzzed robustness: random valid domains meshed by every policy, checked against the input.

The domains come from the families of `quadfront.bench.fuzz` (star polygons with holes, unions
of rectangles, buffered random walks, boxes split into conformal regions, necked shapes) at
scales from 1e-6 to 1e7 across, some far from the origin; hypothesis draws the family's seed
and the scale. Every mesh is checked here, independently of the seeds and of the project's
validator, with shapely against the domain as given: every quad strictly convex and
counter-clockwise, no overlap (the sum of the quad areas is the area of their union), the mesh
area within 0.5 % of the domain's, and the boundary: the densified Hausdorff distance between
the mesh boundary and the domain boundary, and how far the mesh reaches outside the domain, in
element sizes, within `BOUNDARY_H`; the same for each region's quads against the region (the
curves it shares with other regions included). Then the project's own
validator (`quadfront.validate.assert_valid`) checks the mesh too.

Profiles: ``ci`` (the default: derandomized, so every run draws the same examples; a modest
number of them; no example database, hypothesis' files in the system's temporary directory) and ``dev`` (random, many more): ``QUADFRONT_FUZZ_PROFILE=dev pytest
tests/test_fuzz.py``. A mesh that takes longer than `HANG_S` kills the run with the stacks of
every thread (faulthandler), so a hang fails instead of blocking.
"""
from __future__ import annotations

import faulthandler
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

import quadfront
from quadfront.bench import fuzz
from quadfront.meshing import seeded_domain
from quadfront.seeding import MIN_SIZE_DIVISOR
from quadfront.validate import assert_valid

POLICIES = ("rules", "sl", "rl")
FAMILIES = tuple(fuzz.FAMILIES)
QUADS = (60.0, 200.0)
"""Target quads of a fuzzed mesh (the sizes of the families' domains give a few hundred)."""
AREA_RTOL = 5e-3
"""The mesh area within this fraction of the domain's."""
OVERLAP_RTOL = 1e-9
"""The sum of the quad areas and the area of their union agree to this fraction."""
BOUNDARY_H = 0.05
"""Hausdorff distance between the mesh boundary and the domain boundary, and how far a quad
reaches outside the domain, in element sizes (the default boundary tolerance, 0.05 h)."""
COARSE_SHARE = 0.15
"""Share of samples with an element size near the domain's (2 to 30 quads)."""
HANG_S = 120.0
"""A single mesh taking longer than this is a hang."""

settings.register_profile(
    "ci", max_examples=5, deadline=None, derandomize=True, database=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.differing_executors])
settings.register_profile(
    "dev", max_examples=60, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.differing_executors])
PROFILE_NAME = os.environ.get("QUADFRONT_FUZZ_PROFILE", "ci")
PROFILE = settings.get_profile(PROFILE_NAME)
if PROFILE_NAME == "ci":  # hypothesis' caches out of the clone: CI leaves nothing in it
    set_hypothesis_home_dir(Path(tempfile.gettempdir(), "quadfront-hypothesis"))


def local(points: np.ndarray, center: np.ndarray, scale: float) -> np.ndarray:
    return (np.asarray(points, dtype=np.float64) - center) / scale


def boundary_distances(domain, covered, h: float) -> tuple[float, float]:
    """(Hausdorff distance between the boundaries of ``domain`` and ``covered``, how far
    ``covered`` reaches outside ``domain``) in units of ``h``, the boundaries densified to h/20."""
    a = shapely.segmentize(domain.boundary, h / 20.0)
    b = shapely.segmentize(covered.boundary, h / 20.0)
    hausdorff = shapely.hausdorff_distance(a, b)
    outside = shapely.distance(domain, shapely.points(shapely.get_coordinates(b))).max()
    return float(hausdorff) / h, float(outside) / h


def independent_check(s: fuzz.Sample, m: quadfront.Mesh) -> None:
    """Check the mesh against the sample's own polygons with shapely."""
    regions = list(s.regions)
    lo = np.min([p.bounds[:2] for p in regions], axis=0)
    hi = np.max([p.bounds[2:] for p in regions], axis=0)
    center, scale = 0.5 * (lo + hi), float(max(hi - lo))
    # everything in a frame centred on the domain with its larger side 1: offsets of 1e7 and
    # sizes of 1e-6 keep their digits
    dom = [shapely.transform(p, lambda c: local(c, center, scale)) for p in regions]
    h = s.size / scale
    p = local(m.points, center, scale)
    q = np.asarray(m.quads)
    assert q.ndim == 2 and q.shape[1] == 4 and len(q) > 0
    assert len(np.unique(q, axis=None)) == len(p), "a mesh vertex is used by no quad"
    assert (np.sort(q, axis=1)[:, 1:] != np.sort(q, axis=1)[:, :-1]).all(), "repeated corner"

    # every corner strictly convex and counter-clockwise
    c = p[q]                                          # (m, 4, 2)
    e_in = c - np.roll(c, 1, axis=1)
    e_out = np.roll(c, -1, axis=1) - c
    cross = e_in[..., 0] * e_out[..., 1] - e_in[..., 1] * e_out[..., 0]
    bad = np.flatnonzero((cross <= 0).any(axis=1))
    assert len(bad) == 0, f"{len(bad)} quads not convex and CCW, e.g. {m.points[q[bad[0]]]}"

    # no overlap: the quads' areas add up to the area of their union
    cells = shapely.polygons(c)
    areas = shapely.area(cells)
    covered = shapely.union_all(cells)
    total = float(areas.sum())
    assert abs(covered.area - total) <= OVERLAP_RTOL * total, \
        f"quads overlap: sum of areas {total:.12g}, union {covered.area:.12g}"

    # the area of the domain
    domain_area = sum(r.area for r in dom)
    assert abs(total - domain_area) <= AREA_RTOL * domain_area, \
        f"mesh area {total:.9g} vs domain {domain_area:.9g}"

    # the boundary, both densified to h / 20: of the whole domain, and of each region (its
    # curves shared with other regions included)
    union = shapely.union_all(dom)
    hausdorff, outside = boundary_distances(union, covered, h)
    assert hausdorff <= BOUNDARY_H, f"mesh boundary {hausdorff:.3f} h off the domain's"
    assert outside <= BOUNDARY_H, f"a quad reaches {outside:.3f} h outside the domain"
    region = np.asarray(m.region)
    assert set(np.unique(region)) == set(range(len(dom)))
    for k, r in enumerate(dom):
        mine = shapely.union_all(cells[region == k])
        hk, ok = boundary_distances(r, mine, h)
        assert max(hk, ok) <= BOUNDARY_H, \
            f"region {k}: its mesh boundary {hk:.3f} h off, {ok:.3f} h outside the region"


def mesh_and_check(s: fuzz.Sample, policy: str) -> quadfront.Mesh:
    faulthandler.dump_traceback_later(HANG_S, exit=True)
    try:
        m = quadfront.mesh(fuzz.to_geojson(s), s.size, policy=policy)
    finally:
        faulthandler.cancel_dump_traceback_later()
    independent_check(s, m)
    # the project's validator, on the polygon the seeds describe (what the mesh covers
    # exactly), with every seeded corner a mesh vertex, and on the input domain with the
    # boundary rule
    assert_valid(m.points, m.quads, seeded_domain(m.seeds),
                 corners=m.seeds.points[m.seeds.corner])
    assert_valid(m.points, m.quads, m.domain, corners=m.seeds.points[m.seeds.corner],
                 min_size=s.size / MIN_SIZE_DIVISOR)
    return m


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("policy", POLICIES)
@settings(PROFILE)
@given(seed=st.integers(0, 2**32 - 1), log_scale=st.floats(*fuzz.LOG_SCALE))
def test_random_domain_meshes_validly(policy: str, family: str, seed: int,
                                      log_scale: float) -> None:
    s = fuzz.sample(np.random.default_rng(seed), family, seed=seed, quads=QUADS,
                    log_scale=(log_scale, log_scale), coarse_share=COARSE_SHARE)
    mesh_and_check(s, policy)


def test_split_of_a_seed_edge_across_a_neck_stays_on_its_own_curve() -> None:
    # bench fuzz --seed 1 --touching, domain 28: the engine's last resort splits seed edges of a
    # channel a few element sizes wide; the midpoint of one is nearer the far side of the
    # channel than its own curve, and halves of others skip an input vertex by more than half
    # the tolerance. The new vertices go onto the edge's own curve, towards that vertex.
    fams = list(fuzz.FAMILIES) + ["touching"]
    s = fuzz.sample(np.random.default_rng([1, 28]), fams[28 % len(fams)], seed=1, index=28)
    assert s.family == "neck"
    m = quadfront.mesh(fuzz.to_geojson(s), s.size, policy="rules")
    independent_check(s, m)
    # against the input domain only: the split vertices leave the seed polygon for the input
    # curve (by up to the seed edge's deviation)
    assert_valid(m.points, m.quads, m.domain, corners=m.seeds.points[m.seeds.corner],
                 min_size=s.size / MIN_SIZE_DIVISOR)
    assert m.info["fallbacks"].get("region_split", 0) >= 1  # the case is still the one meant


@settings(PROFILE, max_examples=4 * PROFILE.max_examples)
@given(seed=st.integers(0, 2**32 - 1), family=st.sampled_from(FAMILIES))
def test_generated_domains_are_valid_with_rings_apart(seed: int, family: str) -> None:
    s = fuzz.sample(np.random.default_rng(seed), family)
    assert all(p.is_valid for p in s.regions)
    assert fuzz.rings_apart(list(s.regions))
    dom = quadfront.load(fuzz.to_geojson(s))
    assert len(dom.regions) == len(s.regions)
    assert dom.area == pytest.approx(s.area, rel=1e-9)


def test_split_family_makes_conformal_regions() -> None:
    many = [s for s in fuzz.samples(30, 3, ["split"]) if len(s.regions) > 1]
    assert len(many) >= 20
    s = many[0]
    shared = shapely.union_all([a.boundary.intersection(b.boundary) for i, a in
                                enumerate(s.regions) for b in s.regions[i + 1:]])
    assert shared.length > 0
    m = mesh_and_check(s, "rules")
    assert set(np.unique(m.region)) == set(range(len(s.regions)))


def test_touching_family_is_optional_and_touches() -> None:
    assert "touching" not in fuzz.FAMILIES
    s = fuzz.sample(np.random.default_rng(0), "touching")
    assert all(p.is_valid for p in s.regions)
    assert not fuzz.rings_apart(list(s.regions))


def test_the_independent_check_can_fail() -> None:
    s = fuzz.sample(np.random.default_rng(5), "rects", quads=QUADS, log_scale=(0.0, 0.0))
    m = quadfront.mesh(fuzz.to_geojson(s), s.size)
    independent_check(s, m)
    flipped = quadfront.Mesh(points=m.points, quads=m.quads[:, ::-1], region=m.region,
                             boundary_edges=m.boundary_edges, boundary_tag=m.boundary_tag)
    with pytest.raises(AssertionError, match="convex and CCW"):
        independent_check(s, flipped)
    fewer = quadfront.Mesh(points=m.points, quads=m.quads[1:], region=m.region[1:],
                           boundary_edges=m.boundary_edges, boundary_tag=m.boundary_tag)
    used = np.unique(fewer.quads)
    remap = np.full(len(m.points), -1)
    remap[used] = np.arange(len(used))
    fewer.points, fewer.quads = m.points[used], remap[fewer.quads]
    with pytest.raises(AssertionError):
        independent_check(s, fewer)


def test_geojson_with_tuples_is_read() -> None:
    s = fuzz.sample(np.random.default_rng(1), "star")
    geo = {"type": "Feature", "properties": {},
           "geometry": shapely.geometry.mapping(s.regions[0])}   # tuples, not lists
    assert quadfront.load(geo).area == pytest.approx(s.regions[0].area, rel=1e-9)


def test_bench_fuzz_command(capsys: pytest.CaptureFixture[str]) -> None:
    from quadfront.bench.commands import main

    code = main(["fuzz", "--n", "5", "--seed", "3", "--policies", "rules", "--jobs", "0"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "star (rules)" in out and "neck (rules)" in out
    assert out.splitlines()[-2].split()[:6] == ["all", "5", "5", "0", "0", "0"]
