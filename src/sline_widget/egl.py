"""What EGL can render on here: its devices, the vendor libraries glvnd would load, and, when only software GL is
left, why. For `sline-widget info` and bug reports; it makes no GL context and changes nothing.

EGL's device enumeration (EGL_EXT_device_enumeration) lists every device a vendor library offers: an NVIDIA GPU
through the NVIDIA driver's libEGL_nvidia, DRM devices and Mesa's software device (llvmpipe) through libEGL_mesa.
glvnd finds the vendor libraries through JSON files in /usr/share/glvnd/egl_vendor.d and /etc/glvnd/egl_vendor.d,
or only those that ``__EGL_VENDOR_LIBRARY_FILENAMES`` names; a GPU whose driver ships no such file (a container
given the driver's libraries but not its EGL file, as on Colab) is invisible to EGL.
"""

from __future__ import annotations

import ctypes
import json
import os
from pathlib import Path

VENDOR_DIRS = (Path("/etc/glvnd/egl_vendor.d"), Path("/usr/share/glvnd/egl_vendor.d"))
NVIDIA_DRIVER = Path("/proc/driver/nvidia/version")

_EGL_EXTENSIONS = 0x3055
_EGL_VENDOR = 0x3053
_EGL_DRM_DEVICE_FILE_EXT = 0x3233
_EGL_PLATFORM_DEVICE_EXT = 0x313F
_MAX_DEVICES = 16


def vendor_files() -> list[tuple[Path, str]]:
    """(JSON file, the library it names) of every EGL vendor glvnd would consider, in its order."""
    named = os.environ.get("__EGL_VENDOR_LIBRARY_FILENAMES")
    if named:
        files = [Path(f) for f in named.split(":") if f]
    else:
        files = sorted((f for d in VENDOR_DIRS if d.is_dir() for f in d.glob("*.json")), key=lambda f: f.name)
    found = []
    for f in files:
        try:
            library = json.loads(f.read_text())["ICD"]["library_path"]
        except (OSError, ValueError, KeyError, TypeError):
            library = "(unreadable)"
        found.append((f, library))
    return found


def nvidia_driver() -> str | None:
    """The NVIDIA kernel driver's version line, if one is loaded."""
    try:
        return NVIDIA_DRIVER.read_text().splitlines()[0].strip()
    except (OSError, IndexError):
        return None


def devices() -> list[dict]:
    """Every EGL device: {index, vendor, kind ('nvidia', 'software' or 'gpu'), drm (device file or None)}.
    Empty where libEGL or its device enumeration is missing."""
    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return []
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]

    def proc(name, restype, *argtypes):
        address = egl.eglGetProcAddress(name.encode())
        return ctypes.CFUNCTYPE(restype, *argtypes)(address) if address else None

    query_devices = proc(
        "eglQueryDevicesEXT", ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int)
    )
    query_string = proc("eglQueryDeviceStringEXT", ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int)
    platform_display = proc("eglGetPlatformDisplayEXT", ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
    if query_devices is None or query_string is None:
        return []
    handles = (ctypes.c_void_p * _MAX_DEVICES)()
    count = ctypes.c_int(0)
    if not query_devices(_MAX_DEVICES, handles, ctypes.byref(count)):
        return []
    egl.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    egl.eglQueryString.restype = ctypes.c_char_p
    egl.eglQueryString.argtypes = [ctypes.c_void_p, ctypes.c_int]
    found = []
    for index in range(count.value):
        device = handles[index]
        extensions = (query_string(device, _EGL_EXTENSIONS) or b"").decode(errors="replace").split()
        drm = query_string(device, _EGL_DRM_DEVICE_FILE_EXT) if "EGL_EXT_device_drm" in extensions else None
        vendor = ""
        if platform_display is not None:
            # never terminated: EGL hands out one display per device, and the renderer's context may use it
            display = platform_display(_EGL_PLATFORM_DEVICE_EXT, device, None)
            if display and egl.eglInitialize(display, None, None):
                vendor = (egl.eglQueryString(display, _EGL_VENDOR) or b"").decode(errors="replace")
        if "EGL_NV_device_cuda" in extensions or vendor.startswith("NVIDIA"):
            kind = "nvidia"
        elif "EGL_MESA_device_software" in extensions:
            kind = "software"
        else:
            kind = "gpu"
        found.append(
            {
                "index": index,
                "vendor": vendor or "?",
                "kind": kind,
                "drm": drm.decode(errors="replace") if drm else None,
            }
        )
    return found


def software_reason(found: list[dict] | None = None) -> str:
    """Why EGL offers no GPU here, in a sentence with what to do about it."""
    found = devices() if found is None else found
    driver = nvidia_driver()
    nvidia_files = [f for f, library in vendor_files() if "nvidia" in library.lower()]
    if any(d["kind"] == "nvidia" for d in found):
        return "an NVIDIA EGL device is there, but the context was made on another one"
    if driver and not nvidia_files:
        return (
            f"the NVIDIA driver is loaded ({driver}) but glvnd has no EGL vendor file for it: write "
            "/usr/share/glvnd/egl_vendor.d/10_nvidia.json naming libEGL_nvidia.so.0 (see the README, Colab)"
        )
    if driver:
        return (
            f"the NVIDIA driver is loaded ({driver}) and {nvidia_files[0]} names its EGL library, but EGL "
            "lists no NVIDIA device: libEGL_nvidia.so.0 is missing or does not match the driver's version"
        )
    if any(d["kind"] == "gpu" for d in found):
        return "EGL lists a GPU through Mesa, but the context was made on its software device"
    return "no GPU driver is loaded (no /proc/driver/nvidia): Mesa's llvmpipe renders on the CPU"


def preferred_device(found: list[dict] | None = None) -> int:
    """The index of the device to render on: the first NVIDIA one, else the first other GPU, else 0 (Mesa's
    software device). glvnd lists the devices in the order of its vendor files (10_nvidia before 50_mesa), so
    this is usually 0 as well; it matters where a vendor list or a DRM GPU puts another device first."""
    found = devices() if found is None else found
    for kind in ("nvidia", "gpu"):
        for d in found:
            if d["kind"] == kind:
                return d["index"]
    return 0
