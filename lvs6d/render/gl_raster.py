"""An exact id + depth rasteriser on raw OpenGL: the engine of the ground-truth pass.

Each fragment writes its camera z in metres (float32, R32F target) and an integer id (R16I
target), without multisampling; the depth test uses a 32-bit float depth buffer. So a pixel
is covered exactly when its centre is inside a triangle (GL's rasterisation rule, no
anti-aliasing), and its depth is the perspective-correct interpolation of the camera-space z
at that centre, in float32 (not a value read back from the depth buffer).

Pixel centres follow OpenCV: pixel (i, j) has its centre at (u, v) = (i, j). GL puts window
pixel centres at (i + 0.5, j + 0.5), so the projection adds half a pixel to the principal
point. Rows are not flipped: window row 0 is image row ``y0`` of the rendered rectangle, so
``glReadPixels`` returns rows top-down in image order (the mirror image only flips triangle
winding, and culling is off).

A draw covers an arbitrary pixel rectangle ``(x0, y0, w, h)`` of the image plane, which may lie
partly outside the image: that is how silhouettes truncated by the image border are kept.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

_VERT = """
#version 330 core
layout(location = 0) in vec3 position;      // model frame, metres
uniform mat4 cam_from_model;                 // OpenCV camera frame
uniform mat4 clip_from_cam;
out float cam_z;
void main() {
    vec4 p = cam_from_model * vec4(position, 1.0);
    cam_z = p.z;
    gl_Position = clip_from_cam * p;
}
"""

_FRAG = """
#version 330 core
in float cam_z;
uniform int object_id;
layout(location = 0) out float z_out;
layout(location = 1) out int id_out;
void main() { z_out = cam_z; id_out = object_id; }
"""

MAX_CACHED_MESHES = 256   # GPU buffers kept for meshes seen recently (least recently used go)


def clip_from_cam(K: np.ndarray, rect: tuple[int, int, int, int], near_m: float,
                  far_m: float) -> np.ndarray:
    """GL projection of an OpenCV camera onto a pixel rectangle of its image plane.

    Parameters
    ----------
    K : (3, 3) float64
        Camera matrix, pixels, OpenCV convention (pixel i has its centre at u = i).
    rect : (x0, y0, w, h) ints
        The rendered rectangle: output column c, row r is image pixel (x0 + c, y0 + r).
    near_m, far_m : float
        Clipping distances along the camera z, metres.

    Returns
    -------
    (4, 4) float64
        Maps OpenCV camera points to clip space such that the GL window coordinate of a point
        is (u - x0 + 0.5, v - y0 + 0.5), (u, v) = its OpenCV projection.
    """
    x0, y0, w, h = rect
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    # ndc_x = 2 (u - x0 + 0.5) / w - 1 with u = fx X / Z + cx; multiplied by w_clip = Z.
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * fx / w
    P[0, 2] = 2.0 * (cx - x0 + 0.5) / w - 1.0
    P[1, 1] = 2.0 * fy / h
    P[1, 2] = 2.0 * (cy - y0 + 0.5) / h - 1.0
    # ndc_z = -1 at Z = near, +1 at Z = far.
    P[2, 2] = (far_m + near_m) / (far_m - near_m)
    P[2, 3] = -2.0 * far_m * near_m / (far_m - near_m)
    P[3, 2] = 1.0
    return P


@dataclass
class _GpuMesh:
    mesh: object          # the trimesh.Trimesh it was built from (kept so its id stays unique)
    vao: int
    buffers: tuple[int, int]
    n_indices: int


class IdDepthRasterizer:
    """Renders lists of meshes into (camera z, id) images.

    Parameters
    ----------
    context : lvs6d.render.gl_context.GLContext
        The GL context to use (made current before every call).
    near_m, far_m : float
        Clipping distances, metres.
    """

    def __init__(self, context, *, near_m: float, far_m: float):
        from OpenGL import GL
        self._GL = GL
        self.context = context
        self.near_m, self.far_m = float(near_m), float(far_m)
        context.make_current()
        self._program = self._link(_VERT, _FRAG)
        self._loc_model = GL.glGetUniformLocation(self._program, "cam_from_model")
        self._loc_proj = GL.glGetUniformLocation(self._program, "clip_from_cam")
        self._loc_id = GL.glGetUniformLocation(self._program, "object_id")
        self._meshes: OrderedDict[int, _GpuMesh] = OrderedDict()
        self._fbo: int | None = None
        self._fbo_size = (0, 0)
        self._rbos: tuple[int, ...] = ()
        self.max_size = int(GL.glGetIntegerv(GL.GL_MAX_RENDERBUFFER_SIZE))

    # -- GL objects ---------------------------------------------------------------------------

    def _link(self, vert: str, frag: str) -> int:
        GL = self._GL
        prog = GL.glCreateProgram()
        shaders = []
        for src, kind in ((vert, GL.GL_VERTEX_SHADER), (frag, GL.GL_FRAGMENT_SHADER)):
            sh = GL.glCreateShader(kind)
            GL.glShaderSource(sh, src)
            GL.glCompileShader(sh)
            if not GL.glGetShaderiv(sh, GL.GL_COMPILE_STATUS):
                raise RuntimeError(f"shader compile failed: {GL.glGetShaderInfoLog(sh)!r}")
            GL.glAttachShader(prog, sh)
            shaders.append(sh)
        GL.glLinkProgram(prog)
        if not GL.glGetProgramiv(prog, GL.GL_LINK_STATUS):
            raise RuntimeError(f"shader link failed: {GL.glGetProgramInfoLog(prog)!r}")
        for sh in shaders:
            GL.glDeleteShader(sh)
        return prog

    def _gpu_mesh(self, mesh) -> _GpuMesh:
        """Upload ``mesh`` (a trimesh.Trimesh, metres) once; later calls reuse its buffers."""
        GL = self._GL
        key = id(mesh)
        entry = self._meshes.get(key)
        if entry is not None and entry.mesh is mesh:
            self._meshes.move_to_end(key)
            return entry
        vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float32)   # (V, 3)
        faces = np.ascontiguousarray(mesh.faces, dtype=np.uint32)          # (F, 3)
        vao = GL.glGenVertexArrays(1)
        GL.glBindVertexArray(vao)
        vbo, ebo = GL.glGenBuffers(2)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, vbo)
        GL.glBufferData(GL.GL_ARRAY_BUFFER, vertices.nbytes, vertices, GL.GL_STATIC_DRAW)
        GL.glEnableVertexAttribArray(0)
        GL.glVertexAttribPointer(0, 3, GL.GL_FLOAT, GL.GL_FALSE, 12, None)
        GL.glBindBuffer(GL.GL_ELEMENT_ARRAY_BUFFER, ebo)
        GL.glBufferData(GL.GL_ELEMENT_ARRAY_BUFFER, faces.nbytes, faces, GL.GL_STATIC_DRAW)
        GL.glBindVertexArray(0)
        entry = _GpuMesh(mesh, int(vao), (int(vbo), int(ebo)), int(faces.size))
        self._meshes[key] = entry
        while len(self._meshes) > MAX_CACHED_MESHES:
            _, old = self._meshes.popitem(last=False)
            self._free_mesh(old)
        return entry

    def _free_mesh(self, entry: _GpuMesh) -> None:
        GL = self._GL
        GL.glDeleteVertexArrays(1, [entry.vao])
        GL.glDeleteBuffers(2, list(entry.buffers))

    def _ensure_fbo(self, w: int, h: int) -> None:
        """One scratch framebuffer, grown (never shrunk) to hold the largest rectangle yet."""
        GL = self._GL
        if w > self.max_size or h > self.max_size:
            raise ValueError(f"{w} x {h} exceeds GL_MAX_RENDERBUFFER_SIZE {self.max_size}")
        if self._fbo is not None and w <= self._fbo_size[0] and h <= self._fbo_size[1]:
            return
        W, H = max(w, self._fbo_size[0]), max(h, self._fbo_size[1])
        self._free_fbo()
        rbos = [int(r) for r in GL.glGenRenderbuffers(3)]
        fbo = GL.glGenFramebuffers(1)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, fbo)
        for rbo, fmt, attachment in zip(
                rbos, (GL.GL_R32F, GL.GL_R16I, GL.GL_DEPTH_COMPONENT32F),
                (GL.GL_COLOR_ATTACHMENT0, GL.GL_COLOR_ATTACHMENT1, GL.GL_DEPTH_ATTACHMENT)):
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, rbo)
            GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, fmt, W, H)
            GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, attachment, GL.GL_RENDERBUFFER, rbo)
        status = GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER)
        if status != GL.GL_FRAMEBUFFER_COMPLETE:
            raise RuntimeError(f"incomplete framebuffer (status 0x{status:x})")
        self._fbo, self._rbos, self._fbo_size = int(fbo), tuple(rbos), (W, H)

    def _free_fbo(self) -> None:
        GL = self._GL
        if self._fbo is not None:
            GL.glDeleteFramebuffers(1, [self._fbo])
            GL.glDeleteRenderbuffers(len(self._rbos), list(self._rbos))
            self._fbo = None

    # -- drawing ------------------------------------------------------------------------------

    def draw(self, items, K: np.ndarray, rect: tuple[int, int, int, int], *,
             with_depth: bool = True) -> tuple[np.ndarray | None, np.ndarray]:
        """Rasterise meshes into a pixel rectangle of the image plane.

        Parameters
        ----------
        items : iterable of (mesh, T_cam_from_model, object_id)
            ``mesh`` a trimesh.Trimesh in metres; ``T_cam_from_model`` (4, 4) float64 to the
            OpenCV camera frame; ``object_id`` a nonzero int16 (-32768 < id < 32768).
        K : (3, 3) float64
            Camera matrix, OpenCV convention.
        rect : (x0, y0, w, h) ints
            Output column c, row r is image pixel (x0 + c, y0 + r); may extend past the image.
        with_depth : bool
            Read the depth back too (False: ``z_m`` is None, the ids alone are read).

        Returns
        -------
        z_m : (h, w) float32 or None
            Camera z of the nearest surface, metres; 0 where nothing is drawn.
        ids : (h, w) int16
            ``object_id`` of the nearest surface; 0 where nothing is drawn.
        """
        GL = self._GL
        x0, y0, w, h = (int(v) for v in rect)
        self.context.make_current()
        self._ensure_fbo(w, h)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._fbo)
        GL.glDrawBuffers(2, [GL.GL_COLOR_ATTACHMENT0, GL.GL_COLOR_ATTACHMENT1])
        GL.glViewport(0, 0, w, h)
        GL.glEnable(GL.GL_SCISSOR_TEST)   # so the clear only touches the w x h corner used
        GL.glScissor(0, 0, w, h)
        GL.glDisable(GL.GL_CULL_FACE)
        GL.glDisable(GL.GL_BLEND)
        GL.glDisable(GL.GL_MULTISAMPLE)
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glDepthFunc(GL.GL_LESS)
        GL.glDepthMask(GL.GL_TRUE)
        GL.glClearBufferfv(GL.GL_COLOR, 0, np.zeros(4, np.float32))   # z = 0: nothing drawn
        GL.glClearBufferiv(GL.GL_COLOR, 1, np.zeros(4, np.int32))     # id = 0: nothing drawn
        GL.glClearBufferfv(GL.GL_DEPTH, 0, np.ones(1, np.float32))
        GL.glUseProgram(self._program)
        P = clip_from_cam(K, (x0, y0, w, h), self.near_m, self.far_m)
        # GL expects column-major: pass the transpose flag.
        GL.glUniformMatrix4fv(self._loc_proj, 1, GL.GL_TRUE, P.astype(np.float32))
        for mesh, T_cam_from_model, object_id in items:
            g = self._gpu_mesh(mesh)
            GL.glUniformMatrix4fv(self._loc_model, 1, GL.GL_TRUE,
                                  np.asarray(T_cam_from_model, dtype=np.float32))
            GL.glUniform1i(self._loc_id, int(object_id))
            GL.glBindVertexArray(g.vao)
            GL.glDrawElements(GL.GL_TRIANGLES, g.n_indices, GL.GL_UNSIGNED_INT, None)
        GL.glBindVertexArray(0)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        # Rows come top-down in image order. PyOpenGL does not know GL_RED_INTEGER's
        # component count, so it is handed the target arrays.
        z_m = None
        ids = np.empty((h, w), dtype=np.int16)
        if with_depth:
            z_m = np.empty((h, w), dtype=np.float32)
            GL.glReadBuffer(GL.GL_COLOR_ATTACHMENT0)
            GL.glReadPixels(0, 0, w, h, GL.GL_RED, GL.GL_FLOAT, z_m)
        GL.glReadBuffer(GL.GL_COLOR_ATTACHMENT1)
        GL.glReadPixels(0, 0, w, h, GL.GL_RED_INTEGER, GL.GL_SHORT, ids)
        GL.glDisable(GL.GL_SCISSOR_TEST)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
        return z_m, ids

    def close(self) -> None:
        """Free the GPU buffers (the context itself belongs to the caller)."""
        if self.context is None:
            return
        try:
            self.context.make_current()
            for entry in self._meshes.values():
                self._free_mesh(entry)
            self._free_fbo()
            self._GL.glDeleteProgram(self._program)
        finally:
            self._meshes.clear()
            self.context = None
