"""Composite pass: turns the G-buffer and AO targets into the views people look at."""

from __future__ import annotations

import functools

import moderngl
import numpy as np

from app.derived import samples_per_band
from app.gl.programs import ProgramCache
from app.gl.shader_source import vec3_array
from app.passes.targets import FullscreenPass

# The view ids; composite.frag receives them as the defines VIEW_ENV, VIEW_RAW, … (defines()).
VIEWS = {"env": 0, "raw": 1, "filtered": 2, "lit": 3, "lod": 4, "full": 5}
VIEW_TITLES = {
    "env": "Environment only",
    "raw": "Raw AO",
    "filtered": "Filtered AO",
    "lit": "Environment × filtered AO",
    "lod": "Samples per pixel (shader LOD)",
    "full": "Full frame with guard band",
}
# A bright overcast sky over darker ground (linear RGB), so AO is what shapes the image.
SKY = (1.0, 0.98, 0.95)
GROUND = (0.42, 0.40, 0.38)
BACKGROUND = (0.60, 0.68, 0.78)
# The shader-LOD view's colours, linear RGB: 0 samples is black, b bands take LOD_PALETTE[b − 1]
# (as on the talk's Shader LOD slide); one per band up to params.MAX_BANDS. composite.frag
# receives them as the define LOD_PALETTE; app/views.py's legend derives its swatches from them.
LOD_PALETTE = (
    (0.10, 0.30, 0.90),
    (0.10, 0.75, 0.25),
    (0.95, 0.85, 0.10),
    (0.95, 0.35, 0.10),
    (0.85, 0.10, 0.60),
    (0.55, 0.20, 0.95),
    (0.10, 0.85, 0.85),
    (1.00, 1.00, 1.00),
)


# Views one composite pass can draw at once (composite.frag's STATIC_VIEW and EXTRA_VIEW_1..3;
# GL guarantees 8 colour attachments).
VIEWS_PER_PASS = 4
MRT_KEPT = 8  # groups of view textures whose framebuffers run_views keeps


def view_define(view: str) -> str:
    """The GLSL name of a view id: "lod" → VIEW_LOD."""
    return f"VIEW_{view.upper()}"


def defines() -> dict:
    """composite.frag's defines, from the tables above: the shader's in-file copies are only
    defaults (tests/test_shader_facts.py fails if they drift from these). A fresh dict of
    text made once: every composite draw of every GUI frame asks for it."""
    return dict(_defines())


@functools.cache
def _defines() -> tuple:
    return (
        *((view_define(v), i) for v, i in VIEWS.items()),
        ("LOD_PALETTE", vec3_array(LOD_PALETTE)),
    )


class CompositePass:
    def __init__(self, ctx: moderngl.Context, programs: ProgramCache):
        self.ctx = ctx
        self.programs = programs
        self.quad = FullscreenPass(ctx)
        self._targets: dict[tuple[int, int], tuple] = {}
        # The lit views' environment weight w of the last G-buffer (ENV_WEIGHT in
        # composite.frag): (texture, framebuffer, the key it was drawn for).
        self._env: tuple | None = None
        # run_views' framebuffers, one per group of caller textures, oldest first.
        self._mrt: dict[tuple[int, ...], tuple] = {}

    def _target(self, size):
        t = self._targets.get(size)
        if t is None:
            tex = self.ctx.texture(size, 4, dtype="f1")
            t = (tex, self.ctx.framebuffer([tex]))
            self._targets[size] = t
        return t

    def run(
        self,
        view: str,
        *,
        ao_raw,
        ao_filtered,
        z,
        normal,
        spp,
        guard: int,
        camera_to_world: np.ndarray,
        params,
        target: moderngl.Framebuffer | None = None,
        env_key=None,
    ) -> np.ndarray | None:
        """(h, w, 3) uint8 sRGB image, row 0 = top. ``full`` keeps the guard band. ``z`` and
        ``normal``: the G-buffer's targets (R32F z, 0 for sky; RG16 octahedral normal).

        ``target``: a caller-owned framebuffer of the view's size (RGBA8) to draw into instead;
        nothing is read back and None is returned (the GUI shows that texture as it is).

        ``env_key``: what the G-buffer's content is (any hashable that changes when it does;
        Pipeline passes its G-buffer serial). With it, the lit views (lit, full) read the
        environment's blend weight w from a texture kept for that key, drawn when the key
        changes, instead of rebuilding it from the normals on every call: the same arithmetic,
        so the same image (within one 8-bit step where a compiler contracts a multiply-add in
        one program and not the other), and a σ drag composites the lit view for under half
        the work."""
        size = self.view_size(view, z.size, guard)
        if target is not None and tuple(target.size) != size:
            raise ValueError(f"composite target {target.size}, the {view} view is {size}")
        fbo = target if target is not None else self._target(size)[1]
        inputs = dict(ao_raw=ao_raw, ao_filtered=ao_filtered, z=z, normal=normal, spp=spp)
        inputs.update(guard=guard, camera_to_world=camera_to_world, params=params)
        self._draw((view,), fbo, env_key=env_key, **inputs)
        if target is not None:
            return None
        img = np.frombuffer(fbo.read(components=3), dtype=np.uint8).reshape(size[1], size[0], 3)
        return img[::-1].copy()

    def run_views(self, views, textures, **inputs) -> None:
        """Composite up to :data:`VIEWS_PER_PASS` views of one size (not ``full``) in one pass,
        each into its caller-owned RGBA8 texture (the GUI's views): the fetches they share are
        made once. ``inputs``: :meth:`run`'s keyword arguments but ``target``. The same image
        per view as :meth:`run` (tested)."""
        z, guard = inputs["z"], inputs["guard"]
        views, textures = list(views), list(textures)
        if not 1 <= len(views) <= VIEWS_PER_PASS or len(textures) != len(views):
            raise ValueError(f"{len(views)} views, {len(textures)} textures: 1 to 4 of each")
        sizes = {self.view_size(v, z.size, guard) for v in views}
        if "full" in views and len(views) > 1 or len(sizes) != 1:
            raise ValueError(f"views {views} differ in size: composite them apart")
        size = sizes.pop()
        if any(tuple(t.size) != size for t in textures):
            raise ValueError(
                f"composite targets {[t.size for t in textures]}, the views are {size}"
            )
        # Keyed by the texture objects themselves (held here, so an id is not reused while
        # its entry lives; a GL name could be, once the caller releases a texture).
        key = tuple(id(t) for t in textures)
        entry = self._mrt.pop(key, None)
        if entry is None:
            while len(self._mrt) >= MRT_KEPT:  # the oldest group: a size the GUI left
                self._mrt.pop(next(iter(self._mrt)))[0].release()
            entry = (self.ctx.framebuffer(color_attachments=textures), tuple(textures))
        self._mrt[key] = entry  # most recent last
        fbo = entry[0]
        self._draw(tuple(views), fbo, **inputs)

    @staticmethod
    def view_size(view: str, full_size, guard: int) -> tuple[int, int]:
        """(w, h) of a view's image: ``full`` keeps the guard band, the others crop it."""
        w, h = full_size
        return (w, h) if view == "full" else (w - 2 * guard, h - 2 * guard)

    def _draw(
        self,
        views,
        fbo,
        *,
        ao_raw,
        ao_filtered,
        z,
        normal,
        spp,
        guard,
        camera_to_world,
        params,
        env_key=None,
    ) -> None:
        env = None
        if env_key is not None and any(v in ("lit", "full") for v in views):
            env = self.environment_weight(z, normal, camera_to_world, env_key)
        full_w, full_h = z.size
        offset = 0 if views[0] == "full" else guard
        defs = {
            **defines(),
            "STATIC_VIEW": VIEWS[views[0]],
            "ENV_FROM_TEXTURE": int(env is not None),
        }
        for i, v in enumerate(views[1:], start=1):
            defs[f"EXTRA_VIEW_{i}"] = VIEWS[v]
        prog = self.programs.get("fullscreen.vert", "composite.frag", defs)
        for unit, t in enumerate((ao_raw, ao_filtered, z, normal, spp, env)):
            if t is not None:
                t.use(unit)
        spb = samples_per_band(params["s"], params["max_bands"])
        prog.set(
            {
                "t_ao_raw": 0,
                "t_ao_filtered": 1,
                "t_z": 2,
                "t_normal": 3,
                "t_spp": 4,
                "t_env": 5,
                "u_view": VIEWS[views[0]],
                "u_offset_px": (offset, offset),
                "u_full_size_px": (full_w, full_h),
                "u_crop_px": guard,
                # camera→world for normals: the view rotation's transpose, uploaded column-major.
                "u_camera_to_world": np.ascontiguousarray(camera_to_world.T, dtype=np.float32),
                "u_albedo": float(params["albedo"]),
                "u_spb": spb,
                "u_sky": SKY,
                "u_ground": GROUND,
                "u_background": BACKGROUND,
            }
        )
        fbo.use()
        self.quad.draw(prog.program)

    def environment_weight(self, z, normal, camera_to_world, key) -> moderngl.Texture:
        """The lit views' environment blend weight w = ½ + ½·n_y (world normal) for the
        G-buffer ``z``/``normal``: R32F at its full size, −1 on sky. Drawn when ``key``, the
        rotation or the size differs from the last call's, else the texture kept from it."""
        size = tuple(z.size)
        key = (key, size, np.asarray(camera_to_world, np.float64).tobytes())
        if self._env is not None and self._env[2] == key:
            return self._env[0]
        if self._env is None or tuple(self._env[0].size) != size:
            self._release_env()
            tex = self.ctx.texture(size, 1, dtype="f4")
            self._env = (tex, self.ctx.framebuffer([tex]), None)
        tex, fbo, _ = self._env
        prog = self.programs.get(
            "fullscreen.vert", "composite.frag", {**defines(), "ENV_WEIGHT": 1}
        )
        z.use(2)
        normal.use(3)
        prog.set(
            {
                "t_z": 2,
                "t_normal": 3,
                "u_offset_px": (0, 0),
                "u_camera_to_world": np.ascontiguousarray(camera_to_world.T, dtype=np.float32),
            }
        )
        fbo.use()
        self.quad.draw(prog.program)
        self._env = (tex, fbo, key)
        return tex

    def _release_env(self) -> None:
        if self._env is not None:
            self._env[1].release()
            self._env[0].release()
            self._env = None

    def release(self) -> None:
        self._release_env()
        for fbo, _ in self._mrt.values():
            fbo.release()
        self._mrt.clear()
        for tex, fbo in self._targets.values():
            fbo.release()
            tex.release()
        self._targets.clear()
