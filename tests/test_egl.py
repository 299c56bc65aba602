"""What `sline-widget info` says about EGL: the devices, the vendor files, and why software GL when it is."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from sline_widget import egl

NVIDIA = {"index": 0, "vendor": "NVIDIA", "kind": "nvidia", "drm": "/dev/dri/card0"}
MESA = {"index": 1, "vendor": "Mesa Project", "kind": "software", "drm": None}


def test_info_names_the_egl_device_in_use_and_why_it_is_software():
    result = subprocess.run([sys.executable, "-m", "sline_widget", "info"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    rows = dict(line.split(": ", 1) for line in result.stdout.splitlines())
    rows = {k.strip(): v for k, v in rows.items()}
    assert rows["egl devices"].startswith("0: ") and rows["egl device used"].startswith("0 (")
    assert "egl vendor files" in rows and "nvidia driver" in rows
    if rows["software"] == "True":
        assert rows["why software"]
        assert "software" in rows["egl device used"]


def test_enumerating_devices_leaves_the_renderer_working(gl):
    import sline_widget as sw

    scene = sw.examples.protease()
    before = sw.render(scene, 48, 32)
    assert egl.devices(), "EGL renders here, so it lists at least the device it renders on"
    assert np.array_equal(sw.render(scene, 48, 32), before)


def test_vendor_files_follow_glvnd_and_its_override(tmp_path, monkeypatch):
    mine = tmp_path / "10_nvidia.json"
    mine.write_text(json.dumps({"file_format_version": "1.0.0", "ICD": {"library_path": "libEGL_nvidia.so.0"}}))
    broken = tmp_path / "20_broken.json"
    broken.write_text("{")
    monkeypatch.setenv("__EGL_VENDOR_LIBRARY_FILENAMES", f"{mine}:{broken}")
    assert egl.vendor_files() == [(mine, "libEGL_nvidia.so.0"), (broken, "(unreadable)")]
    monkeypatch.delenv("__EGL_VENDOR_LIBRARY_FILENAMES")
    monkeypatch.setattr(egl, "VENDOR_DIRS", (tmp_path,))
    assert [f.name for f, _ in egl.vendor_files()] == ["10_nvidia.json", "20_broken.json"]


def test_the_reason_for_software_gl_says_what_is_missing(monkeypatch):
    driver = "NVRM version: NVIDIA UNIX x86_64 Kernel Module  550.54.15"
    monkeypatch.setattr(egl, "nvidia_driver", lambda: driver)
    monkeypatch.setattr(egl, "vendor_files", lambda: [("50_mesa.json", "libEGL_mesa.so.0")])
    # Colab: the driver is there, glvnd has no vendor file for its EGL library
    assert "no EGL vendor file" in egl.software_reason([MESA]) and "10_nvidia.json" in egl.software_reason([MESA])
    monkeypatch.setattr(egl, "vendor_files", lambda: [("10_nvidia.json", "libEGL_nvidia.so.0")])
    assert "libEGL_nvidia.so.0 is missing" in egl.software_reason([MESA])
    monkeypatch.setattr(egl, "nvidia_driver", lambda: None)
    assert "no GPU driver is loaded" in egl.software_reason([MESA])


def test_the_preferred_device_is_the_nvidia_one():
    assert egl.preferred_device([{**MESA, "index": 0}, {**NVIDIA, "index": 1}]) == 1
    assert (
        egl.preferred_device(
            [{**MESA, "index": 0}, {"index": 1, "vendor": "Mesa Project", "kind": "gpu", "drm": "/dev/dri/card1"}]
        )
        == 1
    )
    assert egl.preferred_device([MESA]) == 0 and egl.preferred_device([]) == 0


def test_info_without_a_context_still_says_what_egl_offers(monkeypatch, capsys):
    from sline_widget import rendering
    from sline_widget.cli import main

    def unavailable():
        raise rendering.GLUnavailableError("headless OpenGL through EGL is not available")

    monkeypatch.setattr(rendering, "gl_info", unavailable)
    assert main(["info"]) == 1
    out, err = capsys.readouterr()
    assert "egl devices" in out and "egl vendor files" in out and "nvidia driver" in out
    assert "EGL is not available" in err and "Traceback" not in err


def test_the_context_goes_on_the_device_egl_prefers_or_the_one_named(monkeypatch):
    from sline_widget import egl
    from sline_widget.rendering import context

    monkeypatch.delenv(context.DEVICE_ENV, raising=False)
    monkeypatch.setattr(egl, "preferred_device", lambda found=None: 2)
    assert context.chosen_device() == 2
    monkeypatch.setenv(context.DEVICE_ENV, "1")
    assert context.chosen_device() == 1
    monkeypatch.setenv(context.DEVICE_ENV, "gpu0")
    with pytest.raises(context.GLUnavailableError, match="SLINE_WIDGET_EGL_DEVICE='gpu0'"):
        context.chosen_device()


def test_a_device_that_is_not_there_is_named_in_the_error():
    env = dict(os.environ, SLINE_WIDGET_EGL_DEVICE="7")
    out = subprocess.run(
        [sys.executable, "-c", "import sline_widget as sw; sw.gl_info()"], env=env, capture_output=True, text=True
    )
    assert out.returncode != 0
    assert "SLINE_WIDGET_EGL_DEVICE=7: no context on that EGL device" in out.stderr
