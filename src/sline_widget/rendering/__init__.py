"""Headless rendering: the GL context, shader programs and the frame passes."""

from .context import GLUnavailableError, gl_info, release_context
from .renderer import Renderer, get_renderer, render

__all__ = ["GLUnavailableError", "Renderer", "get_renderer", "gl_info", "release_context", "render"]
