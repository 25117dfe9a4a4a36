"""Determinism: the same input and options give a bit-identical mesh in a new process, for
every policy (rules, sl, rl). Two fresh interpreters (with different hash seeds, so no set or
dict order can leak into a mesh) print the digests of the same meshes; they must agree with
each other and with the meshes made in this process."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import quadfront
from quadfront.bench import digest

# (case name in the quick digest set) x every policy; mesh options ride along in the case
NAMES = ("example_gear", "example_two_regions", "heldout_glyph_B", "unseen_annulus",
         "layers_square_hole")

_CHILD = """
import json, sys
from quadfront.bench import digest
names = set(sys.argv[1].split(","))
cases = [c for c in digest.cases("quick") if c[0] in names]
print(json.dumps(digest.run(cases, digest.POLICIES)))
"""


def _fresh_process(hash_seed: str) -> dict[str, str]:
    env = dict(os.environ, PYTHONHASHSEED=hash_seed)
    # the child imports the quadfront this process imported (a source tree or an install)
    root = str(Path(quadfront.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
    out = subprocess.run([sys.executable, "-c", _CHILD, ",".join(NAMES)], env=env,
                         capture_output=True, text=True, timeout=900, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_every_policy_gives_the_same_mesh_in_a_new_process() -> None:
    here = digest.run([c for c in digest.cases("quick") if c[0] in NAMES], digest.POLICIES)
    assert len(here) == len(NAMES) * len(digest.POLICIES)
    first, second = _fresh_process("1"), _fresh_process("2")
    for other in (first, second):
        differ = sorted(k for k in here if other.get(k) != here[k])
        assert not differ, f"meshes differ between processes: {differ}"
    # the policies really are different meshers (a digest per policy, not one shared mesh)
    for name in NAMES:
        assert len({here[f"{name}/{p}"] for p in digest.POLICIES}) == len(digest.POLICIES), name


def test_the_same_options_twice_in_one_process_give_the_same_mesh() -> None:
    cases = [c for c in digest.cases("quick") if c[0] in NAMES[:2]]
    assert digest.run(cases) == digest.run(cases)
