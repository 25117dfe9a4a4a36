"""Every shipped example meshes into a valid all-quad mesh (counts recorded per example)."""
from __future__ import annotations

import pytest

import quadfront
from quadfront import examples, validate


def test_examples_are_shipped() -> None:
    assert len(examples.names()) >= 5
    assert {"square_hole", "gear", "two_regions"} <= set(examples.names())


@pytest.mark.parametrize("name", examples.names())
def test_example_meshes_and_validates(name: str, record_property) -> None:
    m = quadfront.mesh(examples.path(name))
    for key, value in (("quads", len(m.quads)), ("vertices", len(m.points)),
                       ("fallbacks", sum(m.info["fallbacks"].values()))):
        record_property(key, value)
    assert len(m.quads) > 0
    assert m.validate() == []
    assert validate.check(m.points, m.quads) == []
    assert m.quality()["sj_worst"] > 0
    assert set(m.region.tolist()) == set(range(len(m.domain.regions)))
