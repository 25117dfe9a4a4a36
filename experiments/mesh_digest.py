"""Digest of the meshes quadfront makes: one sha256 per (domain, policy, options) of the
points and quads arrays, to prove an engine change leaves every mesh bit-identical.

    python experiments/mesh_digest.py --set quick --out before.json
    python experiments/mesh_digest.py --set full --compare before.json

Sets: ``quick`` (shipped examples, a few held-out and unseen domains, layers), ``full`` (quick +
the 37 held-out cases + the five paper domains + random polygons no suite uses). A command line
over ``quadfront.bench.digest`` (public API only).
"""
from __future__ import annotations

import argparse
import json
import sys

from quadfront.bench import digest


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", default="quick", choices=digest.SETS)
    ap.add_argument("--out")
    ap.add_argument("--compare")
    ap.add_argument("--policies", default=",".join(digest.POLICIES))
    a = ap.parse_args(argv)

    def show(key, hexdigest, m, seconds):
        print(f"{key:40s} {hexdigest[:12]} {len(m.quads):7d} quads {seconds:6.2f} s", flush=True)

    res = digest.run(digest.cases(a.set), a.policies.split(","), progress=show)
    print("total", digest.total(res))
    if a.out:
        with open(a.out, "w") as f:
            json.dump(res, f, indent=1, sort_keys=True)
    if a.compare:
        with open(a.compare) as f:
            ref = json.load(f)
        bad, missing = digest.compare(res, ref)
        print(f"compared {len(res)}: {len(bad)} differ, {len(missing)} not in reference")
        for k in bad:
            print("  DIFFERS", k)
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
