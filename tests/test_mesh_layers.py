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


@pytest.mark.parametrize("policy", ["rules", "sl", "rl"])
def test_no_poor_quad_is_left_next_to_a_thinned_stack(policy, learned):
    """A slot with a hole, six layers: the stack is thinned where the hole comes close to the
    slot, and the interior quads next to it were left distorted (worst scaled Jacobian 0.20
    under rules, 0.07 under sl and rl) until the vertices the layers do not own were
    optimised after the split; the layers themselves keep their heights."""
    from quadfront.bench.suites import heldout

    c = heldout(names=["slot_hole_w2h"])[0]
    t = c.size / 40
    m = quadfront.mesh(c.domain, size=c.size, boundary_layers=6, bl_thickness=t, bl_growth=1.2,
                       policy=policy)
    assert m.validate() == []
    assert abs(m.info["layer_first_height"] - t) <= 0.05 * t
    assert abs(m.info["layer_growth"] - 1.2) <= 0.1 * 1.2
    assert m.quality()["sj_worst"] >= 0.3
    if policy != "rules":
        learned(m, quadfront.mesh(c.domain, size=c.size, boundary_layers=6, bl_thickness=t,
                                  bl_growth=1.2, policy="rules"))


def test_paper_airfoil_layers_leave_no_sliver():
    """The paper benchmark's three-element airfoil with its two layers on the holes: the quads
    where the stacks pinch in the slot gaps had a worst scaled Jacobian of 0.06."""
    from quadfront.bench.paper import paper_cases

    c = paper_cases(names=["airfoil"])[0]
    m = quadfront.mesh(c.domain, c.size, boundary_layers=2, bl_on="holes")
    assert m.validate() == []
    assert m.quality()["sj_worst"] >= 0.25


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


def _square_with_round_hole(radius, n=64):
    import numpy as np

    th = np.linspace(0, 2 * np.pi, n, endpoint=False)
    hole = np.c_[5 + radius * np.cos(th), 5 + radius * np.sin(th)][::-1].tolist()
    return {"type": "Polygon",
            "coordinates": [[[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]], hole + [hole[0]]]}


@pytest.mark.parametrize("n", [6, 10])
def test_small_island_gets_room_for_the_whole_stack(n):
    # the stack (0.65 x size for 10 layers) is taller than the curvature-refined first row
    # around an island 1.2 x size across: the first row is re-made as a band, seeds unchanged
    dom = _square_with_round_hole(0.6)
    t = 1.0 / 40
    m = quadfront.mesh(dom, size=1.0, boundary_layers=n, bl_thickness=t, bl_growth=1.2)
    assert m.validate() == []
    assert m.quality()["sj_worst"] > 0
    info = m.info
    assert info["layer_bands"] == 1
    assert abs(info["layer_first_height"] - t) <= 0.05 * t
    assert abs(info["layer_growth"] - 1.2) <= 0.1 * 1.2
    plain = quadfront.mesh(dom, size=1.0)
    assert len(m.seeds.points) == len(plain.seeds.points)


def test_no_room_in_a_narrow_gap_is_said_and_the_mesh_stays_valid():
    # the hole comes within 0.3 of the outer boundary: no band fits, the stack is thinned
    m = quadfront.mesh(_square_with_round_hole(4.7), size=1.0, boundary_layers=10,
                       bl_thickness=1.0 / 40, bl_growth=1.2)
    assert m.validate() == []
    assert m.info["layer_bands"] == 0
    text = m.info["layer_warning_text"]
    assert any(w.startswith("no room made for the layers") for w in text)
    assert any(w.startswith("layers thinned") for w in text)
    assert m.info["layer_warnings"] == len(text)
