"""Choosing and starting the headless OpenGL platform (OSMesa or EGL).

PyOpenGL binds its platform (``PYOPENGL_PLATFORM``) the first time ``OpenGL.platform`` is
imported, and it cannot change afterwards within the process. So the platform is chosen here,
once, before anything imports OpenGL or pyrender:

- ``gl="osmesa"`` / ``gl="egl"``: that platform, or a :class:`GLPlatformError`.
- ``gl="auto"``: the platform OpenGL is already bound to, else the one named by an inherited
  ``PYOPENGL_PLATFORM``, else the first of :data:`AUTO_ORDER` that actually starts. Because a
  failed start cannot be undone in-process, candidates are probed in a short subprocess that
  creates a tiny pyrender ``OffscreenRenderer``; the choice is then exported in
  ``PYOPENGL_PLATFORM`` so worker processes inherit it without probing again.

Depth precision, measured on the development machine (Mesa 22.3.6 llvmpipe behind both
platforms, no GPU) with ``benchmarks/gl_depth_precision.py``: a plane at Z = 0.5, 1 and 2 m,
fronto-parallel and tilted 60 degrees, 320 x 200 px, fx = 300 px, against the analytic depth:

- pyrender's depth on OSMesa: median <= 0.002 mm, max 0.03 mm (all cases);
- pyrender's depth on EGL: <= 0.004 mm fronto-parallel, but median 1.1 / 2.2 / 4.3 mm and
  max 6 / 12 / 24 mm tilted at 0.5 / 1 / 2 m;
- lvs6d's ground-truth pass, either platform: median 0.0003 mm, max 0.0013 mm (float32).

pyrender on OSMesa draws into OSMesa's own buffer without multisampling, so its depth is
exact; on EGL it draws into a 4x multisampled framebuffer whose depth resolve keeps one sample
that is not at the pixel centre: on slanted surfaces the depth is that of a point a fraction
of a pixel away (the "EGL 0.8 mm median off" that was reported). The ground-truth pass
(:mod:`lvs6d.render.gl_raster`: no multisampling, camera z written as float32) is exact on
both, and no lvs6d output uses pyrender's depth. So ground truth is identical on either
platform; ``auto`` tries OSMesa first because it is exact on every path we measured (and
pyrender's RGB on it has no multisample edge blending to differ from the masks), then EGL.
Choose ``egl`` explicitly on a machine with a GPU, where EGL is hardware-accelerated.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from collections.abc import Mapping

import numpy as np

from lvs6d.optional import optional_import

log = logging.getLogger(__name__)

PLATFORMS: tuple[str, ...] = ("osmesa", "egl")
AUTO_ORDER: tuple[str, ...] = ("osmesa", "egl")   # measured: see the module docstring
ENV_VAR = "PYOPENGL_PLATFORM"

# Debian packages that provide each platform's libraries (Mesa's software rasteriser included).
DEBIAN_PACKAGES: dict[str, str] = {
    "osmesa": "libosmesa6",
    "egl": "libegl1 libegl-mesa0 libgl1-mesa-dri",
}

PROBE_TIMEOUT_S = 60.0   # a cold pyrender import plus context creation takes about 1 s

_PROBE_CODE = (
    "import numpy as np\n"
    "if not hasattr(np, 'infty'): np.infty = np.inf\n"
    "import pyrender\n"
    "r = pyrender.OffscreenRenderer(8, 8)\n"
    "r.delete()\n"
)

_selected: str | None = None


class GLPlatformError(RuntimeError):
    """No usable headless OpenGL platform (or a platform clash within the process)."""


def patch_numpy_for_pyrender() -> None:
    """pyrender 0.1.45 uses ``np.infty``, removed in numpy 2: alias it to ``np.inf``."""
    if not hasattr(np, "infty"):
        np.infty = np.inf


def missing_platform_message(failures: Mapping[str, str]) -> str:
    """The error text when no platform starts.

    Parameters
    ----------
    failures : Mapping[str, str]
        Platform name ("osmesa" | "egl") -> why it did not start.
    """
    tried = "; ".join(f"{name}: {why.strip() or 'failed'}" for name, why in failures.items())
    pkgs = " or ".join(f"{DEBIAN_PACKAGES[n]} ({n})" for n in PLATFORMS)
    return (f"No headless OpenGL platform could be started (tried {tried}). "
            f"Install the Debian packages of one: {pkgs}, e.g. `apt-get install libosmesa6`; "
            f"pip packages pyrender and PyOpenGL are needed too. Choose a platform with "
            f"render.gl or the {ENV_VAR} environment variable (osmesa | egl), which must be set "
            f"before OpenGL is first imported in the process.")


def loaded_platform() -> str | None:
    """The platform PyOpenGL is already bound to in this process ("osmesa", "egl", "glx", ...),
    or ``None`` when ``OpenGL.platform`` has not been imported yet."""
    mod = sys.modules.get("OpenGL.platform")
    if mod is None or getattr(mod, "PLATFORM", None) is None:
        return None
    # e.g. OpenGL.platform.osmesa.OSMesaPlatform -> "osmesa"
    return type(mod.PLATFORM).__module__.rsplit(".", 1)[-1].lower()


def probe_platform(name: str, timeout_s: float = PROBE_TIMEOUT_S) -> str | None:
    """Try to start ``name`` in a subprocess; ``None`` when it starts, else why it did not."""
    env = dict(os.environ, **{ENV_VAR: name})
    try:
        res = subprocess.run([sys.executable, "-c", _PROBE_CODE], env=env, timeout=timeout_s,
                             capture_output=True, text=True)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{type(exc).__name__}: {exc}"
    if res.returncode == 0:
        return None
    lines = [line for line in res.stderr.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit status {res.returncode}"


def _keep_egl_display_alive() -> None:
    """Make pyrender's EGL contexts independent of each other.

    pyrender 0.1.45's ``EGLPlatform.delete_context`` calls ``eglTerminate`` on the device's
    display, which EGL shares among every context of the process: deleting one renderer
    breaks all others (EGL_BAD_DISPLAY on their next ``eglMakeCurrent``). The replacement
    destroys only its own context and leaves the display initialised (one per device).
    """
    from pyrender.platforms import egl
    if getattr(egl.EGLPlatform.delete_context, "_lvs6d", False):
        return

    def delete_context(self):
        from OpenGL.EGL import eglDestroyContext
        if self._egl_display is not None and self._egl_context is not None:
            eglDestroyContext(self._egl_display, self._egl_context)
        self._egl_context = None
        self._egl_display = None

    delete_context._lvs6d = True
    egl.EGLPlatform.delete_context = delete_context


def _start_in_process(name: str) -> None:
    """Create and delete a tiny pyrender context; raise :class:`GLPlatformError` on failure."""
    patch_numpy_for_pyrender()
    pyrender = optional_import("pyrender", purpose="OpenGL rendering", pip="pyrender PyOpenGL",
                               error=GLPlatformError)
    if name == "egl":
        _keep_egl_display_alive()
    try:
        r = pyrender.OffscreenRenderer(8, 8)
        r.delete()
    except Exception as exc:   # any failure to start is reported the same way
        raise GLPlatformError(missing_platform_message({name: f"{type(exc).__name__}: {exc}"})) from exc


def select_platform(gl: str = "auto") -> str:
    """Bind PyOpenGL to a headless platform that starts, once per process.

    Parameters
    ----------
    gl : str
        "auto" | "osmesa" | "egl".

    Returns
    -------
    str
        The platform in use, "osmesa" or "egl".
    """
    global _selected
    if gl not in ("auto",) + PLATFORMS:
        raise ValueError(f"gl must be 'auto', 'osmesa' or 'egl', got {gl!r}")
    if _selected is not None:
        if gl not in ("auto", _selected):
            raise GLPlatformError(f"OpenGL already runs on {_selected!r} in this process; it cannot "
                                  f"switch to {gl!r} (start a new process with {ENV_VAR}={gl}).")
        return _selected
    loaded = loaded_platform()
    if loaded is not None:
        if loaded not in PLATFORMS:
            raise GLPlatformError(f"OpenGL was imported with platform {loaded!r} before lvs6d chose a "
                                  f"headless one; set {ENV_VAR}=osmesa or egl in the environment, or "
                                  f"import lvs6d.render before anything that imports OpenGL.")
        if gl not in ("auto", loaded):
            raise GLPlatformError(f"OpenGL was already imported with platform {loaded!r}; it cannot "
                                  f"switch to {gl!r} in this process (set {ENV_VAR}={gl} before the "
                                  f"first import of OpenGL, or use gl='auto').")
        name = loaded
    elif gl != "auto":
        name = gl
    elif os.environ.get(ENV_VAR) in PLATFORMS:
        name = os.environ[ENV_VAR]      # chosen by the user or inherited from a parent process
    else:
        failures: dict[str, str] = {}
        for cand in AUTO_ORDER:
            why = probe_platform(cand)
            if why is None:
                name = cand
                break
            failures[cand] = why
        else:
            raise GLPlatformError(missing_platform_message(failures))
    if loaded is None:
        if os.environ.get(ENV_VAR) not in (None, name):
            log.warning("overriding %s=%s with %s", ENV_VAR, os.environ[ENV_VAR], name)
        os.environ[ENV_VAR] = name
    _start_in_process(name)
    _selected = name
    log.info("headless OpenGL platform: %s", name)
    return name


def import_pyrender(gl: str = "auto"):
    """Select the platform, patch numpy and return the imported ``pyrender`` module."""
    select_platform(gl)
    import pyrender
    return pyrender


class GLContext:
    """A headless OpenGL 3.3+ core context of the selected platform.

    Parameters
    ----------
    gl : str
        "auto" | "osmesa" | "egl"; see :func:`select_platform`.
    width_px, height_px : int
        Size of the default framebuffer. It matters on OSMesa only, where it is the
        in-memory buffer that pyrender draws into (OSMesa has no framebuffer objects for
        pyrender); raw GL passes draw into their own framebuffer objects and keep 1 x 1.
    """

    def __init__(self, gl: str = "auto", *, width_px: int = 1, height_px: int = 1):
        self.platform = select_platform(gl)
        if self.platform == "egl":
            # Imported only here: pyrender.platforms.egl re-binds PyOpenGL to EGL on import.
            from pyrender.platforms import egl
            device = egl.get_device_by_index(int(os.environ.get("EGL_DEVICE_ID", "0")))
            self._platform = egl.EGLPlatform(width_px, height_px, device=device)
        else:
            from pyrender.platforms.osmesa import OSMesaPlatform
            self._platform = OSMesaPlatform(width_px, height_px)
        self._platform.init_context()
        self.make_current()

    @property
    def has_framebuffers(self) -> bool:
        """Whether pyrender draws into (multisampled) framebuffer objects here (EGL) rather
        than into the default framebuffer (OSMesa)."""
        return bool(self._platform.supports_framebuffers())

    def make_current(self) -> None:
        """Bind this context to the calling thread (pyrender renderers bind their own)."""
        self._platform.make_current()

    def read_default_framebuffer(self) -> np.ndarray:
        """(height_px, width_px, 4) uint8 RGBA of the default framebuffer, rows top-down.

        Read through GL even on OSMesa: reading the context's own buffer directly was measured
        to slow the next context's (the ground-truth pass's) draw by ~20 ms at 1920 x 1200.
        """
        import cv2
        from OpenGL import GL
        w, h = self._platform.viewport_width, self._platform.viewport_height
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, 0)
        GL.glReadBuffer(GL.GL_FRONT)
        raw = GL.glReadPixels(0, 0, w, h, GL.GL_RGBA, GL.GL_UNSIGNED_BYTE)
        return cv2.flip(np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 4), 0)   # GL: bottom-up

    def delete(self) -> None:
        if self._platform is not None:
            self._platform.delete_context()
            self._platform = None
