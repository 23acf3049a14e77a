"""G-buffer pass: the scene's GPU mirror and the lean targets an engine has: camera-space z
(R32F, 0 for sky) and the camera-space normal, octahedral in one RG16 word.

Every shader rebuilds a pixel's camera-space point from its z with ``position_from_z``
(shaders/lib/depth.glsl); app/passes/camera_space.py has the same formula and the normal's
decoding on the CPU, so the analysis code (``Pipeline.read_gbuffer``, the ray-traced reference,
the oracles) sees the points and normals the shaders see.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from app.gl.programs import ProgramCache
from app.passes.camera_space import camera_space, write_camera_space
from app.passes.targets import float_texture, normal_texture, read_float, read_normal

NORMALS = {"face": 0, "interpolated": 1}
DEPTH_MODES = {"z32f": 0, "d32f": 1, "d24": 2, "d16": 3}


@dataclass
class _Batch:
    vbo: moderngl.Buffer
    ibo: moderngl.Buffer
    alpha: object  # app.scene.AlphaMask or None
    texture: moderngl.Texture | None
    vaos: dict


class SceneBuffers:
    """Vertex/index buffers for a Scene: opaque meshes in one batch, each masked mesh alone."""

    def __init__(self, ctx: moderngl.Context, scene):
        self.ctx = ctx
        self.batches: list[_Batch] = []
        opaque = [m for m in scene.meshes if m.alpha is None]
        if opaque:
            self._add(opaque, None)
        for m in scene.meshes:
            if m.alpha is not None:
                self._add([m], m.alpha)

    def _add(self, meshes, alpha) -> None:
        verts, idx, base = [], [], 0
        for m in meshes:
            uv = m.uv if m.uv is not None else np.zeros((len(m.positions), 2), np.float32)
            verts.append(np.hstack([m.positions, m.normals, uv]).astype(np.float32))
            idx.append(m.indices.astype(np.uint32) + np.uint32(base))
            base += len(m.positions)
        vdata = np.concatenate(verts) if verts else np.zeros((0, 8), np.float32)
        idata = np.concatenate(idx) if idx else np.zeros((0, 3), np.uint32)
        if idata.size == 0:
            return
        tex = None
        if alpha is not None and alpha.texture is not None:
            a = np.ascontiguousarray(alpha.texture, dtype=np.uint8)
            # Row 0 of the array is the top of the image, which GL puts at t = 0: glTF's
            # v-down uv then samples the right texel with no flip.
            tex = self.ctx.texture((a.shape[1], a.shape[0]), 1, a.tobytes())
            tex.build_mipmaps()
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        elif alpha is not None:
            tex = self.ctx.texture((1, 1), 1, b"\xff")
        self.batches.append(
            _Batch(
                self.ctx.buffer(vdata.tobytes()), self.ctx.buffer(idata.tobytes()), alpha, tex, {}
            )
        )

    def vao(self, batch: _Batch, program: moderngl.Program) -> moderngl.VertexArray:
        vao = batch.vaos.get(program.glo)
        if vao is None:
            attrs = [a for a in ("in_position", "in_normal", "in_uv") if a in program]
            fmt = " ".join(
                ("3f" if a != "in_uv" else "2f")
                if a in attrs
                else ("3x4" if a != "in_uv" else "2x4")
                for a in ("in_position", "in_normal", "in_uv")
            )
            vao = self.ctx.vertex_array(
                program, [(batch.vbo, fmt, *attrs)], index_buffer=batch.ibo, index_element_size=4
            )
            batch.vaos[program.glo] = vao
        return vao

    def release(self) -> None:
        for b in self.batches:
            for vao in b.vaos.values():
                vao.release()
            b.vbo.release()
            b.ibo.release()
            if b.texture is not None:
                b.texture.release()
        self.batches.clear()


class GBufferPass:
    """Outputs ``z`` (R32F camera-space z, < 0 on geometry, 0 for sky) and ``normal``
    (RG16 octahedral camera-space unit normal), (W, H); the depth test uses ``depth``."""

    # 32-bit words written per covered pixel at one layer of geometry: z, the normal, the
    # depth attachment (D24). The clear, overdraw and vertex fetches are not counted.
    IO_WORDS = 3

    def __init__(self, ctx: moderngl.Context, programs: ProgramCache):
        self.ctx = ctx
        self.programs = programs
        self.size = (0, 0)
        self.z = self.normal = self.depth = self.fbo = None
        self.proj_info: tuple[float, float, float, float] | None = None  # of the last run

    def resize(self, size: tuple[int, int]) -> None:
        if size == self.size:
            return
        self.release()
        self.size = size
        self.z = float_texture(self.ctx, size, 1)
        self.normal = normal_texture(self.ctx, size)
        self.depth = self.ctx.depth_texture(size)
        self.fbo = self.ctx.framebuffer([self.z, self.normal], self.depth)

    def camera_space(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, W, 4) float32 camera-space position and normal, GL rows, rebuilt on the CPU
        from the stored z and normal bits as the shaders rebuild them; w = 1 where z ≠ 0
        (geometry), 0 for sky. Needs a ``run`` first (its projection)."""
        if self.proj_info is None:
            raise RuntimeError("run the G-buffer before reading camera-space points")
        return camera_space(read_float(self.z)[..., 0], read_normal(self.normal), self.proj_info)

    def write_camera_space(self, position: np.ndarray, normal: np.ndarray) -> None:
        """Store (H, W, ≥3) camera-space points and normals, GL rows: z from ``position``
        (sky where w = 0, if there is a w), the normal encoded; for tests that need a
        G-buffer the rasteriser would not draw. x and y are not stored: they follow from z."""
        write_camera_space(self.z, self.normal, position, normal)

    def run(
        self,
        buffers: SceneBuffers,
        view: np.ndarray,
        proj: np.ndarray,
        near: float,
        far: float,
        params,
    ) -> None:
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.CULL_FACE)
        self.proj_info = proj_info(proj)
        common = {
            "u_view": view.T.astype(np.float32),
            "u_proj": proj.T.astype(np.float32),
            # inverse-transpose for normals, uploaded column-major: inv(V3)ᵀ transposed.
            "u_normal_matrix": np.linalg.inv(view[:3, :3]).astype(np.float32),
            "u_near": float(near),
            "u_far": float(far) if np.isfinite(far) else -1.0,
        }
        for batch in buffers.batches:
            defines = {
                "NORMALS": NORMALS[params["normals"]],
                "DEPTH_MODE": DEPTH_MODES[params["depth"]],
                "ALPHA_MASK": int(batch.alpha is not None),
            }
            prog = self.programs.get("gbuffer.vert", "gbuffer.frag", defines)
            values = dict(common)
            if batch.alpha is not None:
                batch.texture.use(0)
                values.update(
                    t_alpha=0,
                    u_alpha_factor=float(batch.alpha.factor),
                    u_alpha_cutoff=float(batch.alpha.cutoff),
                )
            prog.set(values)
            buffers.vao(batch, prog.program).render(moderngl.TRIANGLES)
        self.ctx.disable(moderngl.DEPTH_TEST)

    def release(self) -> None:
        for obj in (self.fbo, self.z, self.normal, self.depth):
            if obj is not None:
                obj.release()
        self.z = self.normal = self.depth = self.fbo = None
        self.size = (0, 0)


def proj_info(proj: np.ndarray) -> tuple[float, float, float, float]:
    """(P[0][0], P[1][1], P[2][0], P[2][1]) in GL's column-major indexing (lib/depth.glsl)."""
    return (float(proj[0, 0]), float(proj[1, 1]), float(proj[0, 2]), float(proj[1, 2]))
