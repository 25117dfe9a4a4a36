"""Write the example drawings shipped in this folder: ``bracket.dxf`` and ``logo.svg``.

    python -m quadfront.examples.make_drawings [OUT_DIR]     # needs quadfront[cad] (ezdxf)

``bracket.dxf`` (millimeters): an L-shaped plate on layer PLATE whose outline is LINEs, ARC
fillets and one SPLINE edge, with two CIRCLE holes, a slot (an LWPOLYLINE with bulges) and a
bore; a bushing on layer BUSHING fills the bore (its outer circle is drawn on both layers:
the two regions are conformal there); a TEXT label that is not read. ``logo.svg``: a shape
under a transform, made of lines, cubic Beziers and an arc, with an even-odd hole, a
circle hole by the nonzero rule (drawn the other way round) and a rectangle.
"""
from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["LOGO_SVG", "bracket", "main"]


def bracket(path: Path) -> Path:
    """Write the bracket drawing to ``path`` (a .dxf file) and return the path."""
    import ezdxf

    doc = ezdxf.new("R2010", units=4)  # $INSUNITS 4: millimeters
    doc.layers.add("PLATE")
    doc.layers.add("BUSHING")
    msp = doc.modelspace()
    plate, bush = {"layer": "PLATE"}, {"layer": "BUSHING"}
    r = 6.0
    # the outline, counter-clockwise from the origin; some pieces drawn the other way round
    msp.add_line((r, 0), (120 - r, 0), dxfattribs=plate)
    msp.add_arc((120 - r, r), r, 270, 360, dxfattribs=plate)
    msp.add_line((120, 40 - r), (120, r), dxfattribs=plate)
    msp.add_arc((120 - r, 40 - r), r, 0, 90, dxfattribs=plate)
    msp.add_line((120 - r, 40), (60, 40), dxfattribs=plate)
    msp.add_open_spline([(60, 40), (48, 44), (44, 60), (40, 90)], degree=3, dxfattribs=plate)
    msp.add_line((40, 90), (40, 100 - r), dxfattribs=plate)
    msp.add_arc((40 - r, 100 - r), r, 0, 90, dxfattribs=plate)
    msp.add_line((40 - r, 100), (r, 100), dxfattribs=plate)
    msp.add_arc((r, 100 - r), r, 90, 180, dxfattribs=plate)
    msp.add_line((0, r), (0, 100 - r), dxfattribs=plate)
    msp.add_arc((r, r), r, 180, 270, dxfattribs=plate)
    msp.add_circle((100, 20), 5, dxfattribs=plate)
    msp.add_circle((20, 80), 5, dxfattribs=plate)
    msp.add_lwpolyline([(70, 14, 1), (80, 14, 0), (80, 26, 1), (70, 26, 0)], format="xyb",
                       close=True, dxfattribs=plate)
    msp.add_circle((20, 20), 12, dxfattribs=plate)
    msp.add_circle((20, 20), 12, dxfattribs=bush)
    msp.add_circle((20, 20), 7, dxfattribs=bush)
    msp.add_text("BRACKET", height=5, dxfattribs={"insert": (60, 60), "layer": "PLATE"})
    doc.saveas(path)
    return Path(path)


LOGO_SVG = """<svg xmlns="http://www.w3.org/2000/svg" width="120" height="80" viewBox="0 0 120 80">
  <title>quadfront logo</title>
  <g transform="translate(8 6) rotate(4) scale(1.1)">
    <path fill-rule="evenodd" d="M 0 10 C 0 -2 20 -2 30 4 L 60 4 A 16 16 0 0 1 60 36
             L 20 36 Q 0 36 0 22 Z M 16 14 L 28 14 L 28 26 L 16 26 Z"/>
    <path d="M 44 12 L 70 12 L 70 28 L 44 28 Z M 62 20 A 4 4 0 0 0 54 20 A 4 4 0 0 0 62 20 Z"
          fill="#2060a0" transform="translate(0 24)"/>
  </g>
  <rect x="84" y="54" width="28" height="18" rx="3"/>
  <text x="4" y="76" font-size="6">quadfront</text>
</svg>
"""


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else Path(__file__).resolve().parent
    out.mkdir(parents=True, exist_ok=True)
    print(bracket(out / "bracket.dxf"))
    (out / "logo.svg").write_text(LOGO_SVG, encoding="utf-8")
    print(out / "logo.svg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
