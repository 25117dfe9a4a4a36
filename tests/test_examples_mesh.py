"""Every shipped example meshes into a valid all-quad mesh (counts recorded per example), valid
against the example's own domain, not only against the boundary seeds the mesher made of it."""
from __future__ import annotations

import pytest

import quadfront
from quadfront import examples, validate
from quadfront.cli import CHORD_AREA_RTOL, CHORD_RTOL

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
    if name in POLYGONAL:
        assert validate.check(m.points, m.quads, domain) == []
    else:
        # curved boundaries: the mesh's boundary edges are chords between the seeds (the
        # tolerance `quadfront quality --domain` accepts)
        assert validate.check(m.points, m.quads, domain, chord_rtol=CHORD_RTOL,
                              area_rtol=CHORD_AREA_RTOL) == []
    assert m.quality()["sj_worst"] > 0
    assert set(m.region.tolist()) == set(range(len(m.domain.regions)))
    if policy != "rules":
        learned(m, quadfront.mesh(examples.path(name), policy="rules"))
