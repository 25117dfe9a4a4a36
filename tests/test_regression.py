"""Every mesh stays the same: sha256 digests (``quadfront.bench.digest``) of a fixed set of
domains x policies (rules, sl, rl, net) against the digests stored in tests/data/mesh_digests.json.

The stored digests are those of the baseline commit named in the file. Any change of a mesh --
a point moved by one ulp, quads renumbered, a region id -- fails here, listing the meshes that
differ. After an INTENDED change of the meshes, regenerate the file from the new tree and say
so (and why) in the commit message:

    PYTHONPATH=src python tests/test_regression.py --write "<commit or reason>"

``experiments/mesh_digest.py --set quick|full --compare FILE`` checks the wider sets.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from quadfront.bench import digest

DATA = Path(__file__).parent / "data" / "mesh_digests.json"
NAMES = ("example_airfoil_box", "example_gear", "example_l_shape", "example_square_hole",
         "example_text", "example_two_regions", "heldout_circle", "heldout_disc_3_sectors",
         "heldout_glyph_B", "unseen_poly2", "unseen_annulus", "unseen_star",
         "layers_square_hole")


def regression_cases() -> list:
    cases = [c for c in digest.cases("quick") if c[0] in NAMES]
    assert sorted(c[0] for c in cases) == sorted(NAMES), "a regression case left the quick set"
    return cases


def stored() -> dict:
    return json.loads(DATA.read_text())


def test_the_stored_digests_cover_every_case_and_policy() -> None:
    data = stored()
    assert set(data["digests"]) == {f"{n}/{p}" for n in NAMES for p in digest.POLICIES}
    assert all(len(h) == 64 for h in data["digests"].values())


@pytest.mark.parametrize("policy", digest.POLICIES)
def test_meshes_are_bit_identical_to_the_stored_digests(policy: str) -> None:
    data = stored()
    got = digest.run(regression_cases(), [policy])
    bad, missing = digest.compare(got, data["digests"])
    assert not missing
    assert not bad, (f"{len(bad)} of {len(got)} {policy} meshes differ from the digests of "
                     f"{data['baseline']} (tests/data/mesh_digests.json): {', '.join(bad)}; "
                     "if the change is intended, regenerate (see this file's docstring)")


def test_a_changed_mesh_changes_its_digest() -> None:
    import quadfront

    m = quadfront.mesh(quadfront.examples.path("l_shape"))
    h = digest.digest(m)
    m.points[3, 0] = m.points[3, 0] + abs(m.points[3, 0]) * 2.0**-52 + 1e-300  # one ulp
    assert digest.digest(m) != h
    m = quadfront.mesh(quadfront.examples.path("l_shape"))
    m.quads[0] = m.quads[0][[1, 2, 3, 0]]                     # same quad, other first vertex
    assert digest.digest(m) != h


def _write(reason: str) -> None:
    got = digest.run(regression_cases())
    DATA.write_text(json.dumps({"baseline": reason, "digests": got}, indent=1, sort_keys=True)
                    + "\n")
    print(f"wrote {len(got)} digests to {DATA}")


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] != "--write":
        sys.exit(f"usage: {sys.argv[0]} --write REASON")
    _write(sys.argv[2])
