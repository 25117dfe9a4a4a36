"""In CI (CI=true, as .ci/run runs) the optional test dependencies are installed, so no torch,
Gmsh, drawing (ezdxf, svgelements) or scikit-fem test can pass by being skipped."""
from __future__ import annotations

import importlib
import os

import pytest


@pytest.mark.skipif(os.environ.get("CI", "").lower() not in ("1", "true"), reason="not CI")
@pytest.mark.parametrize("module", ["torch", "gmsh", "tqdm", "ezdxf", "svgelements", "skfem"])
def test_ci_has_the_test_extra(module: str) -> None:
    importlib.import_module(module)
    if module == "torch":
        import torch

        assert torch.__version__.split("+")[0] == "2.13.0", torch.__version__
        assert torch.version.cuda is None  # the CPU build, not the multi-GB CUDA one
