"""Regenerate the figures of the README and docs/method.md: python experiments/make_figures.py

Writes ``examples.png`` (the shipped examples meshed with the defaults, coloured by scaled
Jacobian) and ``airfoil_layers.png`` (NACA 0012 in a box, size 0.02, 4 boundary layers, first
height 0.0015, growth 1.3, with zooms on the trailing and leading edges) into ``--out``
(default docs/img), and prints the layer figures the docs quote.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import quadfront

OUT = Path(__file__).resolve().parents[1] / "docs" / "img"


def airfoil_layers(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    m = quadfront.mesh(quadfront.examples.path("airfoil_box"), size=0.02, boundary_layers=4,
                       bl_thickness=0.0015, bl_growth=1.3)
    assert m.validate() == []
    hole = m.boundary_edges[m.boundary_tag == "hole"]
    xy = m.points[np.unique(hole)]
    te = xy[np.argmax(xy[:, 0])]
    le = xy[np.argmin(xy[:, 0])]
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    m.plot(ax=axes[0], title=f"airfoil in a box, 4 layers ({len(m.quads)} quads)")
    w = 0.03
    m.plot(ax=axes[1], zoom=(te[0] - w, te[1] - w, te[0] + w, te[1] + w), title="trailing edge")
    m.plot(ax=axes[2], zoom=(le[0] - w, le[1] - w, le[0] + w, le[1] + w), title="leading edge")
    fig.tight_layout()
    fig.savefig(out / "airfoil_layers.png", dpi=90)
    plt.close(fig)
    info = m.info
    print(f"airfoil_layers: first height {info['layer_first_height']:.4g}, growth "
          f"{info['layer_growth']:.3g}, EPs added {info['layer_eps_added']}, worst aspect "
          f"{info['aspect_worst_without_layers']:.3g} -> {m.quality()['aspect_worst']:.3g}, worst "
          f"scaled Jacobian {info['sj_worst_without_layers']:.2f} -> {m.quality()['sj_worst']:.2f}")


def examples(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ["square_hole", "gear", "two_regions", "text"]
    fig, axes = plt.subplots(2, 2, figsize=(13, 10))
    for ax, name in zip(axes.flat, names):
        m = quadfront.mesh(quadfront.examples.path(name))
        q = m.quality()
        m.plot(ax=ax, color="quality",
               title=f"{name}: {len(m.quads)} quads, SJ min {q['sj_worst']:.2f} "
                     f"mean {q['sj_mean']:.2f}, EP {100 * q['ep_frac']:.1f}%")
        print(f"{name}: {len(m.quads)} quads, scaled Jacobian worst {q['sj_worst']:.2f} mean "
              f"{q['sj_mean']:.2f}, EP {100 * q['ep_frac']:.1f} %")
    fig.tight_layout()
    fig.savefig(out / "examples.png", dpi=70)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=OUT, help="directory of the PNGs (default docs/img)")
    ap.add_argument("--only", choices=("examples", "airfoil_layers"), default=None,
                    help="only this figure")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    if a.only in (None, "airfoil_layers"):
        airfoil_layers(a.out)
    if a.only in (None, "examples"):
        examples(a.out)


if __name__ == "__main__":
    main()
