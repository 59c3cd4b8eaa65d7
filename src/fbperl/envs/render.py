"""OpenGL backend choice and rendering that fails with a clear message instead of a GL trace.

dm_control picks its GL backend once, when it is first imported, from ``MUJOCO_GL``.
Without a display the automatic choice (GLFW) cannot create a context, so rendering
dies with an opaque ``mujoco.FatalError``. :func:`choose_default_gl_backend` therefore
runs before dm_control is imported (``fbperl.envs`` calls it first) and, only when the
user has not chosen, selects EGL (GPU or Mesa, headless) or else OSMesa (software).
"""

from __future__ import annotations

import ctypes.util
import os
import sys

import numpy as np

from fbperl.errors import EnvironmentError_

GL_ENV_VAR = "MUJOCO_GL"


def choose_default_gl_backend() -> str | None:
    """Set ``MUJOCO_GL`` to a headless backend when unset and no display exists; return the choice."""
    if os.environ.get(GL_ENV_VAR):
        return os.environ[GL_ENV_VAR]
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if not sys.platform.startswith("linux") or has_display:
        return None  # GLFW (dm_control's first choice) works with a display or on macOS
    # Naming a backend whose library is absent would make `import dm_control` itself
    # fail, so only name one that can be loaded; otherwise leave dm_control's fallback.
    for backend, library in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(library):
            os.environ[GL_ENV_VAR] = backend
            return backend
    return None


def _no_gl_message(exc: BaseException) -> str:
    backend = os.environ.get(GL_ENV_VAR, "unset (automatic)")
    return (
        f"rendering needs an OpenGL context, which could not be created (MUJOCO_GL={backend}): "
        f"{type(exc).__name__}: {str(exc).strip().rstrip('.') or 'no detail'}. Headless machines need "
        "MUJOCO_GL=egl (GPU/Mesa EGL, libEGL) or MUJOCO_GL=osmesa (libOSMesa), set before "
        "fbperl or dm_control is imported"
    )


def render_physics(physics, height: int = 240, width: int = 320, camera_id: int | str = 0) -> np.ndarray:
    """Render one RGB frame uint8 (H, W, 3); any GL failure becomes EnvironmentError_."""
    import mujoco

    try:
        frame = physics.render(height=height, width=width, camera_id=camera_id)
    except (mujoco.FatalError, RuntimeError, ImportError, OSError, AttributeError) as exc:
        # AttributeError/ImportError: PyOpenGL raises them when the backend library is
        # missing; FatalError/RuntimeError: context creation failed at run time.
        raise EnvironmentError_(_no_gl_message(exc)) from exc
    return np.asarray(frame, dtype=np.uint8)


def gl_available() -> tuple[bool, str]:
    """Try to create a tiny GL context; return (works, reason) for skipping render tests."""
    try:
        from dm_control import _render

        context = _render.Renderer(max_width=8, max_height=8)
        context.free()
    except Exception as exc:  # any failure means "no GL here"; the reason is reported
        return False, _no_gl_message(exc)
    return True, f"MUJOCO_GL={os.environ.get(GL_ENV_VAR, 'automatic')}"
