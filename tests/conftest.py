import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
needs_data = pytest.mark.skipif(not DATA.exists(), reason=f"shared test data not found at {DATA}")

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


@pytest.fixture
def gl():
    """The process's GL context, checked for a pending GL error before and after the test."""
    from sline_widget.rendering.context import get_context

    ctx = get_context()
    assert ctx.error == "GL_NO_ERROR"
    yield ctx
    assert ctx.error == "GL_NO_ERROR"


@pytest.fixture
def sphere():
    return trimesh.creation.icosphere(subdivisions=4, radius=1.0)


def assert_not_blank(img: np.ndarray):
    """Guard against all-black, all-white or single-colour frames passing a loose check."""
    assert img.ndim == 3 and img.shape[2] == 4
    assert img[..., :3].std() > 5, "the image is a single flat colour"
