"""Does dolfinx read quadfront's .xdmf? Two steps, two interpreters:

    python experiments/xdmf_dolfinx.py write DIR     # quadfront: meshes + the expected tags
    python3 experiments/xdmf_dolfinx.py read DIR     # a Python with dolfinx (e.g. Debian's
                                                     # python3-dolfinx); no quadfront import

``write`` meshes the shipped two_regions example and a plate with two holes, writes
``DIR/NAME.xdmf`` (+ ``.h5``) and ``DIR/NAME.json`` (area, per-tag edge counts and lengths).
``read`` opens each file with ``dolfinx.io.XDMFFile``: ``read_mesh(name="mesh")``,
``read_meshtags(mesh, name="cell_tags" / "facet_tags")``, integrates 1 over the cells, each
region (``dx(tag)``), each boundary tag (``ds(tag)``) and each shared curve (``dS(tag)``), and
prints them beside the expected figures.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path


def write(out: Path) -> None:
    import numpy as np
    from shapely.geometry import Point, box

    import quadfront
    from quadfront.geometry import polygon_area

    plate = box(0, 0, 4, 3).difference(Point(1, 1.5).buffer(0.5, 32)).difference(
        Point(3, 1.5).buffer(0.4, 32))
    out.mkdir(parents=True, exist_ok=True)
    for name, dom, size in (("two_regions", quadfront.examples.path("two_regions"), 0.1),
                            ("plate", plate, 0.2)):
        m = quadfront.mesh(dom, size=size)
        assert m.validate() == []
        m.write(out / f"{name}.xdmf")
        ft = m.facet_tags()
        length = np.linalg.norm(m.points[ft.edges[:, 0]] - m.points[ft.edges[:, 1]], axis=1)
        areas = np.array([polygon_area(m.points[q]) for q in m.quads])
        expected = {
            "cells": len(m.quads),
            "area": float(areas.sum()),
            "regions": {str(r + 1): float(areas[m.region == r].sum())
                        for r in np.unique(m.region).tolist()},
            "facets": {name: [int((ft.values == v).sum()), float(length[ft.values == v].sum())]
                       for name, v in ft.names.items()},
        }
        (out / f"{name}.json").write_text(json.dumps(expected, indent=1) + "\n")
        print(f"wrote {out / name}.xdmf: {len(m.quads)} quads, tags {ft.names}")


def read(out: Path) -> None:
    import dolfinx
    import numpy as np
    import ufl
    from dolfinx import fem
    from dolfinx.io import XDMFFile
    from mpi4py import MPI

    print(f"dolfinx {dolfinx.__version__}")
    for path in sorted(out.glob("*.xdmf")):
        expected = json.loads(path.with_suffix(".json").read_text())
        with XDMFFile(MPI.COMM_WORLD, str(path), "r") as f:
            mesh = f.read_mesh(name="mesh")
            mesh.topology.create_connectivity(1, 2)
            cells = f.read_meshtags(mesh, name="cell_tags")
            facets = f.read_meshtags(mesh, name="facet_tags")
            names = json.loads(f.read_information("facet_tag_names"))
        one = fem.Constant(mesh, 1.0)

        def integral(form) -> float:
            return float(fem.assemble_scalar(fem.form(form)))

        dx = ufl.Measure("dx", domain=mesh, subdomain_data=cells)
        ds = ufl.Measure("ds", domain=mesh, subdomain_data=facets)
        dS = ufl.Measure("dS", domain=mesh, subdomain_data=facets)
        n_cells = mesh.topology.index_map(2).size_local
        print(f"{path.name}: {n_cells} cells (expected {expected['cells']}), area "
              f"{integral(one * ufl.dx):.12g} (expected {expected['area']:.12g})")
        for tag, area in expected["regions"].items():
            print(f"  cell tag {tag}: area {integral(one * dx(int(tag))):.12g} "
                  f"(expected {area:.12g})")
        for name, value in names.items():
            count = int(np.sum(facets.values == value))
            form = one("+") * dS(value) if name.startswith("shared") else one * ds(value)
            n, length = expected["facets"][name]
            print(f"  facet tag {value} {name}: {count} facets (expected {n}), length "
                  f"{integral(form):.12g} (expected {length:.12g})")


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] not in ("write", "read"):
        raise SystemExit(__doc__.split("\n\n")[0] + "\nusage: xdmf_dolfinx.py write|read DIR")
    (write if sys.argv[1] == "write" else read)(Path(sys.argv[2]))
