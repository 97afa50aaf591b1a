"""Whether this machine can open PyBullet's GUI: asked before connecting, because a GUI client
without a display kills the interpreter ("cannot connect to X server") or hangs."""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
import sys


@functools.cache
def display_available() -> bool:
    """True where a window can be opened: Windows and macOS always; elsewhere (X11) only when
    ``DISPLAY`` names an X server that accepts a connection (opened and closed at once with
    libX11, as the GUI would)."""
    if sys.platform.startswith(("win", "darwin")):
        return True
    if not os.environ.get("DISPLAY"):
        return False
    name = ctypes.util.find_library("X11")
    if name is None:
        return False
    try:
        x11 = ctypes.CDLL(name)
    except OSError:
        return False
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    display = x11.XOpenDisplay(None)
    if not display:
        return False
    x11.XCloseDisplay(display)
    return True


NO_DISPLAY = ("render_mode='human' needs a display and this machine has none (DISPLAY is unset or its X "
              "server refuses the connection); use render_mode='rgb_array' for frames, or run where a "
              "display is available")
"""What to do instead: the message of the error raised for a GUI without a display."""
