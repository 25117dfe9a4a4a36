"""Boundary layers through the public API and the CLI, on meshes the engine makes."""
import pytest

import quadfront
from quadfront.cli import main
from quadfront.errors import OptionError


@pytest.mark.parametrize("n", [1, 3, 6])
def test_layers_on_holes_are_valid_and_graded(n):
    t = 0.002
    m = quadfront.mesh(quadfront.examples.path("square_hole"), size=0.05, boundary_layers=n,
                       bl_thickness=t, bl_growth=1.25)
    assert m.validate() == []
    info = m.info
    assert info["layers"] == n
    assert abs(info["layer_first_height"] - t) <= 0.05 * t
    if n > 1:
        assert abs(info["layer_growth"] - 1.25) <= 0.1 * 1.25
    assert m.quality()["aspect_worst"] >= info["aspect_worst_without_layers"]


def test_layers_on_airfoil_trailing_edge_stay_valid():
    m = quadfront.mesh(quadfront.examples.path("airfoil_box"), boundary_layers=4,
                       bl_thickness=0.001)
    assert m.validate() == []
    assert m.quality()["sj_worst"] > 0


def test_layer_options_are_checked():
    with pytest.raises(OptionError, match="boundary layers"):
        quadfront.mesh(quadfront.examples.path("square_hole"), boundary_layers=-1)
    with pytest.raises(OptionError, match="no 'holes' boundary"):
        quadfront.mesh(quadfront.examples.path("l_shape"), boundary_layers=2)


def test_cli_layers(tmp_path, capsys):
    out = tmp_path / "m.vtu"
    assert main(["mesh", "square_hole", "-o", str(out), "--boundary-layers", "2",
                 "--bl-thickness", "0.003"]) == 0
    assert out.exists()
    assert "2 layers" in capsys.readouterr().out
    assert main(["mesh", "square_hole", "-o", str(tmp_path / "x.vtu"), "--bl-growth", "-1",
                 "--boundary-layers", "2"]) == 2
    assert not (tmp_path / "x.vtu").exists()
