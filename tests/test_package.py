import pydoc
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_carries_the_js_bundle_and_sample_data(tmp_path):
    result = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", str(tmp_path)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    (wheel,) = tmp_path.glob("sline_widget-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for expected in ("sline_widget/static/widget.js", "sline_widget/static/widget.css",
                     "sline_widget/examples/data/1hvr.pdb", "sline_widget/rendering/shaders/surface.glsl", "sline_widget/rendering/shaders/lines.glsl"):
        assert expected in names
    assert not [n for n in names if "node_modules" in n or n.startswith("tests/")]
    entry = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    assert "sline-widget = sline_widget.cli:main" in entry


def test_docs_references_point_at_sections_that_exist():
    import re

    headings = {}
    for doc in (ROOT / "docs").glob("*.md"):
        text = doc.read_text()
        # "## 6. Line-search …" and "**6.3 Line search**" both open a section
        headings[doc.name] = set(re.findall(r"^## (\d+)\.", text, re.M)) | set(re.findall(r"\*\*(\d+\.\d+) ", text))
    cited = []
    for path in [*(ROOT / "src").rglob("*.py"), *(ROOT / "src").rglob("*.glsl"), *(ROOT / "tests").glob("*.py"),
                 *(ROOT / "benchmarks").glob("*.py")]:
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


@pytest.mark.filterwarnings("ignore:Widget.widgets is deprecated:DeprecationWarning")  # pydoc reads every attribute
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
