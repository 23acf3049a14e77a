"""Which GLFW platform the GUI runs on: a window on a display, or none at all."""

from __future__ import annotations

import os

from app.frontend import UsageError


def use_null_platform() -> None:
    """GLFW's null platform with an EGL context: a window-less GUI (screenshots, tests).

    Works with imgui-bundle's GLFW 3.5 (not pip's 3.4), hence imgui_bundle first: it points
    pip's glfw at its own libglfw."""
    # isort: off
    import imgui_bundle  # noqa: F401  (first: it sets PYGLFW_LIBRARY for pip's glfw)
    import glfw

    # isort: on

    os.environ.setdefault("AOSTUDIO_NATIVE_DIALOGS", "0")
    glfw.init_hint(glfw.PLATFORM, glfw.PLATFORM_NULL)
    if not glfw.init():
        raise UsageError("GLFW's null platform did not start; run under xvfb-run instead")
    glfw.window_hint(glfw.CONTEXT_CREATION_API, glfw.EGL_CONTEXT_API)
