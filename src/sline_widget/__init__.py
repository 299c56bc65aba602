"""sline-widget: Sline illustrative rendering of biomedical surfaces in Jupyter (Lichtenberg et al., VCBM 2016)."""

from . import examples, geometry
from .animation import save_animation
from .batch import render_many
from .errors import LoadError, UnitsWarning
from .export import save_png
from .mesh import Mesh
from .offline import save_html
from .picking import PickImage, pick, pick_image
from .rendering import GLUnavailableError, gl_info, render
from .scene import Camera, Group, Label, Light, Scene, Structure
from .vector import save_svg

__version__ = "0.1.0"


def __getattr__(name):
    # the widget pulls in ipywidgets and anywidget: only when asked for
    if name == "SlineWidget":
        from .widget import SlineWidget

        return SlineWidget
    raise AttributeError(f"module 'sline_widget' has no attribute {name!r}")


__all__ = [
    "Camera",
    "GLUnavailableError",
    "Group",
    "Label",
    "Light",
    "LoadError",
    "Mesh",
    "PickImage",
    "Scene",
    "SlineWidget",
    "Structure",
    "UnitsWarning",
    "examples",
    "geometry",
    "gl_info",
    "pick",
    "pick_image",
    "render",
    "render_many",
    "save_animation",
    "save_html",
    "save_png",
    "save_svg",
]
