"""The build hook's JS step (hatch-jupyter-builder's `build-function`): npm builds js/ into
src/sline_widget/static/, as hatch-jupyter-builder's own npm_builder does, but without npm it stops with one line
that says what to install instead of the builder's traceback.

An sdist carries the built bundle (`skip-if-exists` in pyproject.toml), so building a wheel from it needs no Node.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

BUNDLE = Path(__file__).parent / "src" / "sline_widget" / "static" / "widget.js"


def build(target_name: str, version: str, npm: str = "npm", **kwargs) -> None:
    from hatch_jupyter_builder import npm_builder

    if shutil.which(npm) is None:
        if BUNDLE.exists():
            # an editable install keeps the bundle built before; a change in js/ needs npm to show
            print(
                f"sline-widget: {npm} not found; using the JS bundle already built in {BUNDLE.parent}", file=sys.stderr
            )
            return
        # SystemExit, not an exception: pip shows its message alone, with no traceback around it
        raise SystemExit(
            f"sline-widget: building the JS front end needs Node.js and npm ('{npm}' is not on PATH): "
            "install them (https://nodejs.org, or `apt-get install nodejs npm`), or install "
            "sline-widget from a wheel or an sdist, which carry the built bundle"
        )
    npm_builder(target_name, version, npm=npm, **kwargs)
