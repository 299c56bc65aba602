import os
import pydoc
import shutil
import subprocess
import sys
import tarfile
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _without_node(tmp_path_factory) -> dict:
    """The environment with no npm or node on PATH, and no PYTHONPATH pointing into a checkout."""
    empty = tmp_path_factory.mktemp("no-node-bin")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return {**env, "PATH": str(empty)}


def _run(args, **kwargs):
    result = subprocess.run(args, capture_output=True, text=True, timeout=600, **kwargs)
    assert result.returncode == 0, (result.stdout + result.stderr)[-3000:]
    return result


@pytest.fixture(scope="module")
def sdist(tmp_path_factory):
    out = tmp_path_factory.mktemp("sdist")
    _run([sys.executable, "-m", "build", "--sdist", "--outdir", str(out), str(ROOT)])
    (path,) = out.glob("sline_widget-*.tar.gz")
    return path


@pytest.fixture(scope="module")
def wheel(sdist, tmp_path_factory):
    """The wheel built from the sdist on a machine without Node: the sdist carries the built bundle."""
    out = tmp_path_factory.mktemp("wheel")
    _run(
        [sys.executable, "-m", "pip", "wheel", str(sdist), "--no-deps", "-q", "-w", str(out)],
        env=_without_node(tmp_path_factory),
    )
    (path,) = out.glob("sline_widget-*.whl")
    return path


@pytest.mark.packaging
def test_sdist_carries_the_built_bundle_and_the_docs(sdist):
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    for expected in (
        "src/sline_widget/static/widget.js",
        "src/sline_widget/static/widget.css",
        "src/sline_widget/static/offline.js",
        "build_js.py",
        "LICENSE",
        "docs/algorithms.md",
        "js/widget.js",
        "package.json",
    ):
        assert expected in names
    assert not [n for n in names if "node_modules" in n]


@pytest.mark.packaging
def test_wheel_carries_the_js_bundle_and_sample_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for expected in (
        "sline_widget/static/widget.js",
        "sline_widget/static/widget.css",
        "sline_widget/static/offline.js",
        "sline_widget/examples/data/1hvr.pdb",
        "sline_widget/rendering/shaders/surface.glsl",
        "sline_widget/rendering/shaders/lines.glsl",
        "sline_widget-0.1.0.dist-info/licenses/LICENSE",
    ):
        assert expected in names
    assert not [n for n in names if "node_modules" in n or n.startswith("tests/")]
    entry = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    assert "sline-widget = sline_widget.cli:main" in entry


@pytest.mark.packaging
def test_the_wheel_in_a_clean_venv_imports_and_renders_outside_the_tree(wheel, tmp_path, tmp_path_factory):
    # the venv sees the system's packages (numpy, moderngl, …: no downloads) but its own sline-widget first
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(system_site_packages=True, with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q", str(wheel)])
    env = {**_without_node(tmp_path_factory), "PATH": str(env_dir / "bin")}
    probe = (
        "import sline_widget as sw, numpy as np; from sline_widget.widget import SlineWidget; "
        "img = sw.render(sw.examples.protease(), 64, 48); "
        "print(sw.__file__); print(img.shape, int(np.ptp(img[..., :3])))"
    )
    out = _run([str(python), "-c", probe], cwd=tmp_path, env=env).stdout.splitlines()
    assert out[0].startswith(str(env_dir)), f"imported {out[0]}, not the installed wheel"
    shape, spread = out[1].rsplit(" ", 1)
    assert shape == "(48, 64, 4)" and int(spread) > 50
    _run([str(env_dir / "bin" / "sline-widget"), "demo", "-o", "demo.png", "--size", "80x60"], cwd=tmp_path, env=env)
    assert (tmp_path / "demo.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.packaging
def test_a_checkout_without_node_or_bundle_fails_with_one_clear_line(tmp_path, tmp_path_factory):
    checkout = tmp_path / "checkout"  # a fresh clone: the bundle is not in git
    shutil.copytree(
        ROOT,
        checkout,
        ignore=shutil.ignore_patterns(
            ".git", "node_modules", "static", "__pycache__", "build", "dist", "results", "*.egg-info"
        ),
    )
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(checkout), "--no-deps", "-w", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=600,
        env=_without_node(tmp_path_factory),
    )
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert "building the JS front end needs Node.js and npm" in output
    assert "Traceback" not in output and "Could not find cmd" not in output


def test_docs_references_point_at_sections_that_exist():
    import re

    headings = {}
    for doc in (ROOT / "docs").glob("*.md"):
        text = doc.read_text()
        # "## 6. Line-search …" and "**6.3 Line search**" both open a section
        headings[doc.name] = set(re.findall(r"^## (\d+)\.", text, re.M)) | set(re.findall(r"\*\*(\d+\.\d+) ", text))
    cited = []
    for path in [
        *(ROOT / "src").rglob("*.py"),
        *(ROOT / "src").rglob("*.glsl"),
        *(ROOT / "tests").glob("*.py"),
        *(ROOT / "benchmarks").glob("*.py"),
    ]:
        for name, sections in re.findall(r"docs/(\w+\.md) (§[\d.,–§ ]+)", path.read_text()):
            cited.append((path.name, name))
            assert name in headings, f"{path.name} cites docs/{name}, which does not exist"
            for number in re.findall(r"\d+(?:\.\d+)?", sections):
                assert number in headings[name], f"{path.name} cites docs/{name} §{number}, which has no such section"
    assert len(cited) >= 5
    for link in re.findall(r"\]\((docs/[\w.]+)\)", (ROOT / "README.md").read_text()):
        assert (ROOT / link).is_file(), link


def test_license_is_the_mit_text_the_metadata_names():
    assert 'license = { text = "MIT" }' in (ROOT / "pyproject.toml").read_text()
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # pydoc reads ipywidgets' deprecated class attributes
def test_every_widget_trait_has_help():
    import anywidget

    from sline_widget.widget import SlineWidget

    own = set(SlineWidget.class_traits()) - set(anywidget.AnyWidget.class_traits())
    assert len(own) >= 18
    assert not [name for name in sorted(own) if not SlineWidget.class_traits()[name].help]
    assert "JPEG quality" in pydoc.render_doc(SlineWidget, renderer=pydoc.plaintext)


def test_help_of_the_scene_classes_leaves_their_checks_out():
    import sline_widget as sw

    for cls in (sw.Camera, sw.Structure, sw.Light):
        text = pydoc.render_doc(cls, renderer=pydoc.plaintext)
        assert "_check_" not in text and "orbit" in pydoc.render_doc(sw.Camera, renderer=pydoc.plaintext)
