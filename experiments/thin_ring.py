"""A ring thinner than the element size (docs/limitations.md): python experiments/thin_ring.py

The annulus between radii 2 and 1.9 (0.1 wide; shapely buffers of 64 segments a quarter) at
size 0.2, meshed by ``rules`` with the default seeding and with the narrow-part bound on the
seeds (``quadfront.seeding.LFS_FACTOR``, 0 by default) at 0.5 and 1.0. Prints quads and the
scaled Jacobian of each.
"""
from __future__ import annotations

import argparse

from shapely.geometry import Point

import quadfront
import quadfront.seeding


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=float, default=0.2)
    ap.add_argument("--lfs", default="0,0.5,1.0", help="LFS_FACTOR values, comma-separated")
    a = ap.parse_args()
    ring = Point(0, 0).buffer(2.0, 64).difference(Point(0, 0).buffer(1.9, 64))
    default = quadfront.seeding.LFS_FACTOR
    try:
        for lfs in (float(v) for v in a.lfs.split(",")):
            quadfront.seeding.LFS_FACTOR = lfs
            m = quadfront.mesh(ring, size=a.size)
            q = m.quality()
            print(f"LFS_FACTOR {lfs:g}: {len(m.quads)} quads, scaled Jacobian mean "
                  f"{q['sj_mean']:.3f} worst {q['sj_worst']:.3f}; valid {m.validate() == []}")
    finally:
        quadfront.seeding.LFS_FACTOR = default


if __name__ == "__main__":
    main()
