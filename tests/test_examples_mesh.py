"""Every shipped example meshes into a valid all-quad mesh (counts recorded per example), valid
against the example's own domain, not only against the boundary seeds the mesher made of it."""
from __future__ import annotations

import pytest

import quadfront
from quadfront import examples, validate
from quadfront.seeding import MIN_SIZE_DIVISOR
from quadfront.validate import boundary_distance

# examples whose boundary is straight segments: the mesh boundary is the domain's exactly
POLYGONAL = {"l_shape", "two_regions"}


def test_examples_are_shipped() -> None:
    assert len(examples.names()) >= 5
    assert {"square_hole", "gear", "two_regions"} <= set(examples.names())
    assert POLYGONAL <= set(examples.names())


@pytest.mark.parametrize("policy", quadfront.POLICIES)
@pytest.mark.parametrize("name", examples.names())
def test_example_meshes_and_validates(name: str, policy: str, record_property,
                                      learned) -> None:
    m = quadfront.mesh(examples.path(name), policy=policy)
    for key, value in (("quads", len(m.quads)), ("vertices", len(m.points)),
                       ("fallbacks", sum(m.info["fallbacks"].values()))):
        record_property(key, value)
    assert len(m.quads) > 0
    assert m.validate() == []
    assert validate.check(m.points, m.quads) == []
    domain = quadfront.load(examples.path(name))
    # the default boundary tolerance: within 0.05 times the local element size (never counted
    # below the seeder's size floor)
    assert validate.check(m.points, m.quads, domain,
                          min_size=m.info["size"] / MIN_SIZE_DIVISOR) == []
    distance = boundary_distance(m.points, m.quads, domain)
    if name in POLYGONAL:
        assert distance < 1e-9 * m.info["size"]
    else:
        # curved boundaries: the mesh's boundary edges are chords between the seeds
        assert 0 < distance <= 0.05 * m.info["size"]
    assert m.quality()["sj_worst"] > 0
    assert set(m.region.tolist()) == set(range(len(m.domain.regions)))
    if policy != "rules":
        learned(m, quadfront.mesh(examples.path(name), policy="rules"))
