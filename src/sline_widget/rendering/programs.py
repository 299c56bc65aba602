"""Shader loading: one ``.glsl`` file per program, its stages selected by ``#define *_SHADER``.

The loader puts ``#version``, the stage define and the caller's defines in front, expands
``#include "file.glsl"`` (shared functions such as the view-dependent fields), and emits ``#line`` directives
with a source-string number per file, so compiler messages point at the right file and line.
"""

from __future__ import annotations

import re
from functools import cache
from importlib import resources

STAGES = {"vertex_shader": "VERTEX_SHADER", "geometry_shader": "GEOMETRY_SHADER", "fragment_shader": "FRAGMENT_SHADER"}
_INCLUDE = re.compile(r'^\s*#include\s+"([\w.]+)"\s*$', re.M)


@cache
def source(name: str) -> str:
    return resources.files(__package__).joinpath("shaders").joinpath(name).read_text()


def expand(name: str, files: list[str] | None = None) -> str:
    """The text of `name` with its includes spliced in; `files` collects the file order (#line numbers)."""
    files = [] if files is None else files
    if name not in files:
        files.append(name)
    number = files.index(name)
    out, last = [], 0
    text = source(name)
    for m in _INCLUDE.finditer(text):
        out.append(text[last : m.start()])
        line = text.count("\n", 0, m.end()) + 2
        out.append(expand(m[1], files) + f"\n#line {line} {number}\n")
        last = m.end() + 1
    out.append(text[last:])
    return f"#line 1 {number}\n" + "".join(out)


def program(ctx, name: str, defines: tuple[tuple[str, str], ...] = (), varyings: tuple[str, ...] = ()):
    """Compile `shaders/<name>.glsl` with every stage whose define appears in it.

    varyings : outputs to capture with transform feedback (a vertex-only program).
    """
    text = expand(f"{name}.glsl")
    head = "#version 450 core\n" + "".join(f"#define {k} {v}\n" for k, v in defines)
    stages = {
        arg: f"{head}#define {define}\n{text}"
        for arg, define in STAGES.items()
        if f"defined {define}" in text or f"ifdef {define}" in text
    }
    if varyings:
        return ctx.program(**stages, varyings=list(varyings))
    return ctx.program(**stages)
