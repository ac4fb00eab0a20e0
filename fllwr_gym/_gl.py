"""Choose MuJoCo's OpenGL backend for headless rendering, before ``mujoco`` is imported.

MuJoCo reads ``MUJOCO_GL`` once, when ``import mujoco`` runs (``mujoco.rendering.classic.gl_context``):
unset, it uses GLFW, which needs a display. ``import fllwr_gym`` imports this module first thing, and
it calls :func:`select_headless_backend`: without ``MUJOCO_GL`` and without a display (Linux), it sets
``MUJOCO_GL=egl`` when an EGL device can be initialised (what ``mujoco.egl`` needs:
``EGL_EXT_device_enumeration``; Mesa's libEGL has a software device), else ``osmesa`` when libOSMesa
loads (Debian: ``apt-get install libosmesa6``; without it ``MUJOCO_GL=osmesa`` fails with PyOpenGL's
``NullFunctionError``), with ``PYOPENGL_PLATFORM`` to match (``mujoco.osmesa`` and ``mujoco.egl`` refuse
another). A ``MUJOCO_GL`` already set is left alone; a ``PYOPENGL_PLATFORM`` already set (``egl`` or
``osmesa``) decides. If mujoco was imported before fllwr_gym, its choice is already made: nothing
changes, and rendering without a display needs ``MUJOCO_GL`` set by hand.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
from collections.abc import Callable, MutableMapping

__all__ = ["choose_backend", "egl_available", "osmesa_available", "select_headless_backend"]

HEADLESS_BACKENDS = ("egl", "osmesa")
_EGL_PLATFORM_DEVICE_EXT = 0x313F


def _load(names: tuple[str, ...], stem: str) -> ctypes.CDLL | None:
    found = ctypes.util.find_library(stem)
    for name in (*names, *([found] if found else [])):
        try:
            return ctypes.CDLL(name)
        except OSError:
            continue
    return None


def egl_available() -> bool:
    """Whether libEGL loads and one of its devices initialises (the device platform mujoco.egl uses)."""
    lib = _load(("libEGL.so.1", "libEGL.so"), "EGL")
    if lib is None:
        return False
    lib.eglGetProcAddress.restype = ctypes.c_void_p
    lib.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    query_address = lib.eglGetProcAddress(b"eglQueryDevicesEXT")
    display_address = lib.eglGetProcAddress(b"eglGetPlatformDisplayEXT")
    if not query_address or not display_address:
        return False
    query_devices = ctypes.CFUNCTYPE(
        ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int)
    )(query_address)
    platform_display = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p)(
        display_address
    )
    lib.eglInitialize.restype = ctypes.c_uint
    lib.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    lib.eglTerminate.argtypes = [ctypes.c_void_p]
    devices = (ctypes.c_void_p * 16)()
    count = ctypes.c_int(0)
    if not query_devices(16, devices, ctypes.byref(count)):
        return False
    for device in devices[: count.value]:
        display = platform_display(_EGL_PLATFORM_DEVICE_EXT, device, None)
        if display and lib.eglInitialize(display, None, None):
            lib.eglTerminate(display)
            return True
    return False


def osmesa_available() -> bool:
    """Whether libOSMesa loads (what PyOpenGL's osmesa platform opens)."""
    return _load(("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"), "OSMesa") is not None


def choose_backend(
    environ: MutableMapping[str, str],
    platform: str = sys.platform,
    egl: Callable[[], bool] = egl_available,
    osmesa: Callable[[], bool] = osmesa_available,
) -> str | None:
    """The ``MUJOCO_GL`` to set, or ``None`` to leave mujoco's default (set already, a display, not Linux,
    or neither headless library usable). Probes only when it has to."""
    if environ.get("MUJOCO_GL") or not platform.startswith("linux"):
        return None
    if environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"):
        return None
    pinned = environ.get("PYOPENGL_PLATFORM", "").lower()
    if pinned:
        return pinned if pinned in HEADLESS_BACKENDS else None
    if egl():
        return "egl"
    if osmesa():
        return "osmesa"
    return None


def select_headless_backend(environ: MutableMapping[str, str] = os.environ) -> str | None:
    """Set ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``) in ``environ`` as :func:`choose_backend` says, if
    mujoco is not imported yet; returns what it set."""
    if "mujoco" in sys.modules:
        return None
    backend = choose_backend(environ)
    if backend is not None:
        environ["MUJOCO_GL"] = backend
        environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


select_headless_backend()
