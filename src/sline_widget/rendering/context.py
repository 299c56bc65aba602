"""The one place a GL context is made: lazily, once per process, headless on EGL.

EGL needs no display, so the same code runs on Mesa's llvmpipe (CPU, any server or CI machine) and on an
NVIDIA GPU's EGL driver. moderngl's default backend would look for an X display (``XOpenDisplay``) instead.
"""

from __future__ import annotations

import os
import threading
from typing import Any

_lock = threading.Lock()
_context = None
_device: int | None = None
DEVICE_ENV = "SLINE_WIDGET_EGL_DEVICE"

EGL_HINT = (
    "headless OpenGL through EGL is not available. On Debian/Ubuntu install the packages that provide it: "
    "`apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri` (Mesa, CPU rendering), or the NVIDIA driver's "
    "EGL library (libnvidia-egl / libEGL_nvidia.so) on a GPU machine"
)


class GLUnavailableError(RuntimeError):
    """No OpenGL 4.5 context could be made; the message says which packages provide one."""


def get_context():
    """The process's moderngl context (OpenGL 4.5 core), made on first use."""
    global _context, _device
    with _lock:
        if _context is None:
            import moderngl

            _device = chosen_device()
            try:
                # moderngl's hints type **settings as dicts
                settings: dict = {"backend": "egl", "require": 450, "device_index": _device}
                _context = moderngl.create_standalone_context(**settings)
                _remember_handles(_context)
            except Exception as e:  # moderngl/glcontext raise bare Exceptions naming the missing library
                if DEVICE_ENV in os.environ:
                    raise GLUnavailableError(
                        f"{DEVICE_ENV}={os.environ[DEVICE_ENV]}: no context on that EGL "
                        f"device ({e}); `sline-widget info` lists the devices"
                    ) from None
                raise GLUnavailableError(f"{EGL_HINT}. ({type(e).__name__}: {e})") from None
        return _context


def chosen_device() -> int:
    """The EGL device to render on: $SLINE_WIDGET_EGL_DEVICE if set (as VTK's VTK_DEFAULT_EGL_DEVICE_INDEX picks
    one of several GPUs), else the first NVIDIA device, else the first other GPU, else 0 (`egl.preferred_device`)."""
    from .. import egl

    given = os.environ.get(DEVICE_ENV)
    if given is not None:
        if not given.strip().isdigit():
            raise GLUnavailableError(f"{DEVICE_ENV}={given!r}: must be an EGL device index, 0 or more")
        return int(given)
    try:
        return egl.preferred_device()
    except Exception:  # a driver whose enumeration fails: moderngl's own default
        return 0


def device_index() -> int | None:
    """The EGL device the context was made on (None before it is made)."""
    return _device


def make_current(ctx) -> bool:
    """Make `ctx` current on this thread again: another EGL user in the process (VTK's off-screen
    renderer, say) leaves its own context current, and moderngl does not switch back by itself. Returns False
    when ours cannot be made current any more: VTK terminates the EGL display it shares with us on close."""
    ctx.__enter__()  # binds the context; the matching __exit__ would unbind it again, so it is not called
    egl, handles = _egl(), _handles.get(id(ctx))
    if egl is None or handles is None:
        return True
    if egl.eglGetCurrentContext() != handles[3]:
        egl.eglMakeCurrent(*handles)
    return egl.eglGetCurrentContext() == handles[3]


def _egl():
    global _libegl
    if _libegl is None:
        import ctypes

        try:
            _libegl = ctypes.CDLL("libEGL.so.1")
            for name in ("eglGetCurrentContext", "eglGetCurrentDisplay", "eglGetCurrentSurface"):
                getattr(_libegl, name).restype = ctypes.c_void_p
            _libegl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
        except OSError:
            _libegl = False
    return _libegl or None


def _remember_handles(ctx) -> None:
    """The EGL display, surfaces and context of a context just made (it is current then)."""
    egl = _egl()
    if egl is not None and egl.eglGetCurrentContext():
        EGL_DRAW, EGL_READ = 0x3059, 0x305A
        _handles[id(ctx)] = (
            egl.eglGetCurrentDisplay(),
            egl.eglGetCurrentSurface(EGL_DRAW),
            egl.eglGetCurrentSurface(EGL_READ),
            egl.eglGetCurrentContext(),
        )


_libegl: Any = None  # ctypes.CDLL, False where there is none, None before the first look
_handles: dict = {}


_users: list = []


def on_release(forget) -> None:
    """Have `forget()` called whenever the context goes, so whoever holds GL objects made in it (the
    renderer) drops them; the users import this module, never the other way round."""
    _users.append(forget)


def _forget_users() -> None:
    for forget in _users:
        forget()


def ensure_live_context():
    """The process's context, made anew (with a new renderer) if another EGL user invalidated it."""
    global _context
    ctx = get_context()
    if make_current(ctx):
        return ctx
    with _lock:
        _forget_users()  # their GL objects died with the old context
        _context = None
    return get_context()


def release_context() -> None:
    """Release the context and everything made in it (the next `get_context` makes a new one)."""
    global _context
    with _lock:
        if _context is not None:
            _forget_users()
            _context.release()
            _context = None


def gl_info() -> dict:
    """What renders: vendor, renderer (e.g. 'llvmpipe (LLVM 15…)' or 'NVIDIA H100…'), versions and limits."""
    ctx = get_context()
    info = ctx.info
    return {
        "backend": "egl",
        "vendor": info["GL_VENDOR"],
        "renderer": info["GL_RENDERER"],
        "version": info["GL_VERSION"],
        "glsl": ctx.version_code,
        "max_texture_size": info["GL_MAX_TEXTURE_SIZE"],
        "max_renderbuffer_size": info["GL_MAX_RENDERBUFFER_SIZE"],
        "max_viewport_dims": tuple(info["GL_MAX_VIEWPORT_DIMS"]),
        "max_samples": info["GL_MAX_SAMPLES"],
        "software": "llvmpipe" in info["GL_RENDERER"].lower() or "softpipe" in info["GL_RENDERER"].lower(),
    }
