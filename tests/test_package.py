import subprocess
import sys
import zipfile
from pathlib import Path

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
