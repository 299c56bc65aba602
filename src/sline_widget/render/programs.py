"""Shader loading: one ``.glsl`` file per program, its stages selected by ``#define *_SHADER``.

The loader puts ``#version``, the stage define and the caller's defines in front and resets the line
number with ``#line 1``, so compiler messages point at the right line of the file.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

STAGES = {"vertex_shader": "VERTEX_SHADER", "geometry_shader": "GEOMETRY_SHADER",
          "fragment_shader": "FRAGMENT_SHADER"}


@lru_cache(maxsize=None)
def source(name: str) -> str:
    return resources.files(__package__).joinpath("shaders", f"{name}.glsl").read_text()


def program(ctx, name: str, defines: tuple[tuple[str, str], ...] = ()):
    """Compile `shaders/<name>.glsl` with every stage whose define appears in it."""
    text = source(name)
    head = "#version 450 core\n" + "".join(f"#define {k} {v}\n" for k, v in defines)
    stages = {arg: f"{head}#define {define}\n#line 1\n{text}"
              for arg, define in STAGES.items() if f"defined {define}" in text or f"ifdef {define}" in text}
    return ctx.program(**stages)
