"""The view area: a grid of views or one large view with thumbnails, the A/B wipe, pixel zoom,
and the mouse/keyboard camera.

Mouse over a view: left-drag orbits, right-drag (or Shift+left) pans, the wheel dollies,
Ctrl+wheel zooms into pixels (nearest filtering from 1:1 up, so noise and haloes show as
texels), middle-drag moves the zoomed window. Keys while the mouse is over the views: W/A/S/D
fly, Q/E down/up, Shift faster, F resets the camera to fit the scene. In the wipe, drag the
split line. Every grid tile shares one zoom window, so the same texels sit side by side.

The textures are the renderer's GL textures as they are (row 0 = bottom): uv here is image
order, (0, 0) = top left, and :func:`_gl_uv` flips V where it meets ImGui.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import moderngl
from imgui_bundle import imgui

from app.gui.renderer import SPECS, VIEWS, algos_for
from app.views import LOD_PALETTE

ZOOMS = (1, 2, 4, 8, 16, 32)
GRID_DEFAULT = ["env", "raw", "filtered", "lit"]
SPLIT_GRAB_PX = 6.0
THUMB_H = 92.0


@dataclass
class ViewerState:
    layout: str = "grid"  # "grid" | "single"
    grid: list[str] = field(default_factory=lambda: list(GRID_DEFAULT))
    main: str = "lit"
    wipe: bool = False
    wipe_b: str = "raw"
    split: float = 0.5  # wipe position, 0..1 of the view's width
    zoom: float = 0.0  # texel → screen-pixel magnification; 0 = fit the view
    centre: tuple[float, float] = (0.5, 0.5)  # zoom window centre, uv (0,0) = top-left

    def primary(self) -> list[str]:
        """Views the artist is looking at (updated even while interacting)."""
        if self.layout == "grid":
            return [v for v in self.grid if v in VIEWS] or ["lit"]
        out = [self.main]
        if self.wipe and self.wipe_b != self.main:
            out.append(self.wipe_b)
        return out

    def thumbnails(self) -> list[str]:
        """The other views of the algorithms on screen (the View menu lists every view)."""
        if self.layout == "grid":
            return []
        algos = algos_for(self.primary())
        return [v for v in VIEWS if v != self.main and SPECS[v].algo in algos]

    def visible(self) -> list[str]:
        """Everything on screen, thumbnails included (updated once things are still)."""
        return self.primary() + [v for v in self.thumbnails() if v not in self.primary()]

    def to_json(self) -> dict:
        return {
            "layout": self.layout,
            "grid": list(self.grid),
            "main": self.main,
            "wipe": self.wipe,
            "wipe_b": self.wipe_b,
            "split": self.split,
            "zoom": self.zoom,
            "centre": list(self.centre),
        }

    @classmethod
    def from_json(cls, d: dict) -> ViewerState:
        s = cls()
        s.layout = d.get("layout", s.layout) if d.get("layout") in ("grid", "single") else "grid"
        s.grid = [v for v in d.get("grid", s.grid) if v in VIEWS] or list(GRID_DEFAULT)
        s.main = d.get("main") if d.get("main") in VIEWS else s.main
        s.wipe = bool(d.get("wipe", False))
        s.wipe_b = d.get("wipe_b") if d.get("wipe_b") in VIEWS else s.wipe_b
        s.split = min(1.0, max(0.0, float(d.get("split", 0.5))))
        s.zoom = max(0.0, float(d.get("zoom", 0.0)))
        c = d.get("centre", (0.5, 0.5))
        s.centre = (float(c[0]), float(c[1]))
        return s


@dataclass
class Input:
    """What the mouse and keys did to the views this frame (the studio applies it)."""

    orbit: tuple[float, float] = (0.0, 0.0)
    pan: tuple[float, float] = (0.0, 0.0)
    dolly: float = 0.0
    fly: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fast: bool = False
    reset: bool = False
    active: bool = False  # a drag or a key is in progress: render previews
    pick: str | None = None  # a thumbnail clicked
    view_height_px: float = 1.0


def _fit(tex_size, box_min, box_size):
    """The largest rect of the texture's aspect centred in the box: (min, size)."""
    tw, th = tex_size
    s = min(box_size[0] / tw, box_size[1] / th)
    w, h = tw * s, th * s
    return (box_min[0] + (box_size[0] - w) / 2, box_min[1] + (box_size[1] - h) / 2), (w, h), s


def _uv_window(state: ViewerState, tex_size, rect_size, fit_scale):
    """uv0, uv1 of the texels shown in a rect, and the effective magnification."""
    z = state.zoom if state.zoom > fit_scale else fit_scale
    if z <= fit_scale:
        return (0.0, 0.0), (1.0, 1.0), fit_scale
    hw = rect_size[0] / z / tex_size[0] / 2
    hh = rect_size[1] / z / tex_size[1] / 2
    cu = min(max(state.centre[0], hw), 1 - hw)
    cv = min(max(state.centre[1], hh), 1 - hh)
    state.centre = (cu, cv)
    return (cu - hw, cv - hh), (cu + hw, cv + hh), z


class Viewer:
    def __init__(self):
        self.state = ViewerState()
        self.titles = dict(VIEWS)  # the studio adds progress (the reference's rays)
        self.legends: dict[str, str] = {}  # a line of text at the bottom of a view
        self._dragging_split = False
        self.hover_text = ""
        self.drawn: dict[str, int] = {}  # view → GL name of the texture drawn this frame
        self.rects: dict[str, tuple] = {}  # view → (min, size) on screen, this frame
        self.lod_swatches: list[tuple[float, float, tuple[int, int, int]]] = []  # x, y, rgb

    # -- drawing -------------------------------------------------------------------------
    def draw(self, textures: dict[str, moderngl.Texture], pixel, lod_info) -> Input:
        """Draw the views into the rest of the current window; return the input for them.

        ``textures``: view → GL texture (row 0 = bottom); ``pixel(view, x, y)``: the sRGB
        bytes of one texel, (x, y) from the top left, for the readout under the mouse."""
        st = self.state
        inp = Input()
        self.drawn = {}
        avail = imgui.get_content_region_avail()
        origin = imgui.get_cursor_screen_pos()
        size = (max(avail.x, 16.0), max(avail.y, 16.0))
        thumbs = st.layout == "single" and size[1] > 3 * THUMB_H
        main_h = size[1] - (THUMB_H + 8 if thumbs else 0)
        imgui.invisible_button(
            "##views",
            (size[0], main_h),
            imgui.ButtonFlags_.mouse_button_left
            | imgui.ButtonFlags_.mouse_button_right
            | imgui.ButtonFlags_.mouse_button_middle,
        )
        hovered = imgui.is_item_hovered()
        active = imgui.is_item_active()
        if hovered:
            imgui.set_item_key_owner(imgui.Key.mouse_wheel_y)
        dl = imgui.get_window_draw_list()
        rects = []  # (view, rect_min, rect_size, tex_size, fit_scale)
        if st.layout == "grid":
            views = st.primary()
            n = len(views)
            cols = 1 if n == 1 else 2 if n <= 4 else 3
            rows = math.ceil(n / cols)
            cw, ch = size[0] / cols, main_h / rows
            for i, v in enumerate(views):
                r, c = divmod(i, cols)
                box = (origin.x + c * cw + 2, origin.y + r * ch + 2)
                rects.append((v, box, (cw - 4, ch - 4)))
        else:
            rects.append((st.main, (origin.x, origin.y), (size[0], main_h)))
        placed = []
        for v, box, bsize in rects:
            tex = textures.get(v)
            if tex is None:
                _label(dl, box, f"{self.titles.get(v, v)}: rendering…")
                continue
            pmin, psize, fit = _fit(tex.size, box, bsize)
            placed.append((v, pmin, psize, tex, fit))
            uv0, uv1, z = _uv_window(st, tex.size, psize, fit)
            tex.filter = _filter(tex, z)
            pmax = (pmin[0] + psize[0], pmin[1] + psize[1])
            if st.layout == "single" and st.wipe and textures.get(st.wipe_b) is not None:
                self._draw_wipe(dl, textures, v, pmin, psize, uv0, uv1, z)
            else:
                self._image(dl, v, tex, pmin, pmax, uv0, uv1)
                _label(dl, (pmin[0] + 4, pmin[1] + 4), self.titles.get(v, v))
            if v == "lod" and lod_info is not None:
                self.lod_swatches = _lod_key(dl, (pmin[0] + 4, pmax[1] - 24), *lod_info)
            wiped = st.layout == "single" and st.wipe and st.wipe_b in textures
            for name, right in ((v, False), (st.wipe_b if wiped else None, True)):
                if name in self.legends:
                    text = self.legends[name]
                    x = pmax[0] - imgui.calc_text_size(text).x - 12 if right else pmin[0] + 4
                    _label(dl, (x, pmax[1] - 26), text)
            if z > fit:
                _label(dl, (pmin[0] + psize[0] / 2 - 18, pmin[1] + 4), f"{z:g}:1")
        if thumbs:
            self._thumbnails(dl, textures, origin, size, main_h, inp)
        self._interact(inp, placed, hovered, active, main_h)
        inp.view_height_px = placed[0][2][1] if placed else main_h
        self.rects = {v: (pmin, psize) for v, pmin, psize, _, _ in placed}
        self._hover_readout(placed, pixel)
        return inp

    def _image(self, dl, view: str, tex, pmin, pmax, uv0=(0.0, 0.0), uv1=(1.0, 1.0)) -> None:
        """Draw a GL texture's image-order uv window into a rect (V flipped for GL rows)."""
        a, b = _gl_uv(uv0, uv1)
        dl.add_image(imgui.ImTextureRef(tex.glo), pmin, pmax, a, b)
        self.drawn[view] = tex.glo

    def _draw_wipe(self, dl, textures, a, pmin, psize, uv0, uv1, z):
        st = self.state
        b = st.wipe_b
        ta, tb = textures[a], textures[b]
        tb.filter = ta.filter
        xs = pmin[0] + psize[0] * st.split
        us = uv0[0] + (uv1[0] - uv0[0]) * st.split
        pmax = (pmin[0] + psize[0], pmin[1] + psize[1])
        self._image(dl, a, ta, pmin, (xs, pmax[1]), uv0, (us, uv1[1]))
        self._image(dl, b, tb, (xs, pmin[1]), pmax, (us, uv0[1]), uv1)
        dl.add_line((xs, pmin[1]), (xs, pmax[1]), imgui.IM_COL32(255, 210, 60, 255), 2.0)
        _label(dl, (pmin[0] + 4, pmin[1] + 4), f"A: {self.titles.get(a, a)}")
        tb_text = f"B: {self.titles.get(b, b)}"
        w = imgui.calc_text_size(tb_text).x
        _label(dl, (pmax[0] - w - 12, pmin[1] + 4), tb_text)
        # Split handle: drag the line.
        mouse = imgui.get_mouse_pos()
        near = abs(mouse.x - xs) <= SPLIT_GRAB_PX and pmin[1] <= mouse.y <= pmax[1]
        if near or self._dragging_split:
            imgui.set_mouse_cursor(imgui.MouseCursor_.resize_ew)
        if near and imgui.is_mouse_clicked(imgui.MouseButton_.left):
            self._dragging_split = True
        if self._dragging_split:
            if imgui.is_mouse_down(imgui.MouseButton_.left):
                st.split = min(1.0, max(0.0, (mouse.x - pmin[0]) / max(psize[0], 1.0)))
            else:
                self._dragging_split = False

    def _thumbnails(self, dl, textures, origin, size, main_h, inp: Input):
        st = self.state
        others = st.thumbnails()
        y = origin.y + main_h + 8
        w = min(size[0] / max(len(others), 1), THUMB_H * 16 / 9 + 8)
        imgui.set_cursor_screen_pos((origin.x, y))
        for i, v in enumerate(others):
            x = origin.x + i * w
            imgui.set_cursor_screen_pos((x, y))
            if imgui.invisible_button(f"##thumb_{v}", (w - 6, THUMB_H)):
                inp.pick = v
            if imgui.is_item_hovered():
                imgui.set_tooltip(f"{VIEWS.get(v, v)}: click to show it large")
            tex = textures.get(v)
            if tex is not None:
                pmin, psize, fit = _fit(tex.size, (x, y), (w - 6, THUMB_H))
                if v not in st.primary():
                    tex.filter = _filter(tex, fit)
                self._image(dl, v, tex, pmin, (pmin[0] + psize[0], pmin[1] + psize[1]))
            dl.add_rect((x, y), (x + w - 6, y + THUMB_H), imgui.IM_COL32(90, 90, 100, 255))
            dl.push_clip_rect((x, y), (x + w - 6, y + THUMB_H), True)
            _label(dl, (x + 3, y + 3), self.titles.get(v, v), small=True)
            dl.pop_clip_rect()

    # -- input ---------------------------------------------------------------------------
    def _interact(self, inp: Input, placed, hovered: bool, active: bool, main_h: float):
        io = imgui.get_io()
        st = self.state
        if self._dragging_split:
            inp.active = True
            return
        if active:
            d = io.mouse_delta
            left = imgui.is_mouse_down(imgui.MouseButton_.left)
            right = imgui.is_mouse_down(imgui.MouseButton_.right)
            middle = imgui.is_mouse_down(imgui.MouseButton_.middle)
            zoomed = placed and st.zoom > placed[0][4]
            if middle and zoomed:
                v, pmin, psize, tex, fit = placed[0]
                z = st.zoom
                st.centre = (
                    st.centre[0] - d.x / (z * tex.size[0]),
                    st.centre[1] - d.y / (z * tex.size[1]),
                )
            elif right or middle or (left and io.key_shift):
                inp.pan = (d.x, d.y)
            elif left:
                inp.orbit = (d.x, d.y)
            inp.active = True
        if hovered and io.mouse_wheel != 0:
            if io.key_ctrl:
                self._zoom_at(placed, io.mouse_wheel)
            else:
                inp.dolly = io.mouse_wheel
        if (hovered or active) and not io.want_text_input:
            k = imgui.is_key_down
            fwd = float(k(imgui.Key.w)) - float(k(imgui.Key.s))
            right = float(k(imgui.Key.d)) - float(k(imgui.Key.a))
            up = float(k(imgui.Key.e)) - float(k(imgui.Key.q))
            if fwd or right or up:
                inp.fly = (fwd * io.delta_time, right * io.delta_time, up * io.delta_time)
                inp.fast = io.key_shift
                inp.active = True
            if imgui.is_key_pressed(imgui.Key.f, False) and not io.key_ctrl:
                inp.reset = True

    def _zoom_at(self, placed, wheel: float):
        st = self.state
        mouse = imgui.get_mouse_pos()
        hit = next(
            (
                p
                for p in placed
                if p[1][0] <= mouse.x <= p[1][0] + p[2][0]
                and p[1][1] <= mouse.y <= p[1][1] + p[2][1]
            ),
            placed[0] if placed else None,
        )
        if hit is None:
            return
        v, pmin, psize, tex, fit = hit
        uv0, uv1, z = _uv_window(st, tex.size, psize, fit)
        # The texel under the cursor stays under it.
        fx, fy = (mouse.x - pmin[0]) / psize[0], (mouse.y - pmin[1]) / psize[1]
        u = uv0[0] + (uv1[0] - uv0[0]) * fx
        w = uv0[1] + (uv1[1] - uv0[1]) * fy
        if wheel > 0:
            nz = next((x for x in ZOOMS if x > z * 1.001), ZOOMS[-1])
        else:
            nz = next((x for x in reversed(ZOOMS) if x < z * 0.999), 0.0)
            if nz <= fit:
                nz = 0.0
        st.zoom = nz
        if nz == 0.0:
            st.centre = (0.5, 0.5)
            return
        hw = psize[0] / nz / tex.size[0]
        hh = psize[1] / nz / tex.size[1]
        st.centre = (u - (fx - 0.5) * hw, w - (fy - 0.5) * hh)

    def _hover_readout(self, placed, pixel) -> None:
        """The view, pixel and value under the mouse, for the status line (one texel read,
        only when the texel or the view changes: the renderer caches it)."""
        mouse = imgui.get_mouse_pos()
        self.hover_text = ""
        for v, pmin, psize, tex, fit in placed:
            if not (
                pmin[0] <= mouse.x < pmin[0] + psize[0] and pmin[1] <= mouse.y < pmin[1] + psize[1]
            ):
                continue
            w, h = tex.size
            uv0, uv1, _ = _uv_window(self.state, tex.size, psize, fit)
            fx, fy = (mouse.x - pmin[0]) / psize[0], (mouse.y - pmin[1]) / psize[1]
            x = int((uv0[0] + (uv1[0] - uv0[0]) * fx) * w)
            y = int((uv0[1] + (uv1[1] - uv0[1]) * fy) * h)
            x, y = min(max(x, 0), w - 1), min(max(y, 0), h - 1)
            rgb = pixel(v, x, y)
            if rgb is None:
                return
            r, g, b = rgb
            self.hover_text = f"{self.titles.get(v, v)} px ({x}, {y}): rgb {r} {g} {b}"
            return


def _gl_uv(uv0, uv1) -> tuple[tuple[float, float], tuple[float, float]]:
    """Image-order uv (v = 0 at the top) → a GL texture's (row 0 at the bottom)."""
    return (uv0[0], 1.0 - uv0[1]), (uv1[0], 1.0 - uv1[1])


def _filter(tex, magnification: float) -> tuple[int, int]:
    """Nearest from 1:1 up (texels stay sharp squares, for noise and haloes), else linear.
    (Mipmaps for the minified grid tiles were tried: no faster on llvmpipe.)"""
    if magnification >= 1.0:
        return (moderngl.NEAREST, moderngl.NEAREST)
    return (moderngl.LINEAR, moderngl.LINEAR)


def _label(dl, pos, text: str, small: bool = False) -> None:
    size = imgui.calc_text_size(text)
    pad = 2 if small else 4
    dl.add_rect_filled(
        (pos[0], pos[1]),
        (pos[0] + size.x + 2 * pad, pos[1] + size.y + 2 * pad),
        imgui.IM_COL32(20, 20, 24, 190),
        3.0,
    )
    dl.add_text((pos[0] + pad, pos[1] + pad), imgui.IM_COL32(240, 240, 240, 255), text)


def _lod_key(dl, pos, spb: int, bands: int, lod: bool, s: int) -> list:
    """The samples-per-pixel key on the LOD view: black = 0, one colour per band count
    (b bands take min(s, b·ceil(s/B)) samples), in the sRGB bytes the view shows
    (app.views.LOD_PALETTE). Returns each swatch's centre and colour."""
    entries = [((0, 0, 0), "0")] if lod else []
    entries += [(LOD_PALETTE[b - 1], str(min(s, spb * b))) for b in range(1, bands + 1)]
    x, y = pos
    total = sum(imgui.calc_text_size(t).x + 24 for _, t in entries) + 8
    dl.add_rect_filled((x, y - 2), (x + total, y + 20), imgui.IM_COL32(20, 20, 24, 200), 3.0)
    x += 4
    swatches = []
    for (r, g, b), text in entries:
        dl.add_rect_filled((x, y + 2), (x + 14, y + 16), imgui.IM_COL32(r, g, b, 255))
        dl.add_rect((x, y + 2), (x + 14, y + 16), imgui.IM_COL32(200, 200, 200, 255))
        dl.add_text((x + 18, y + 1), imgui.IM_COL32(240, 240, 240, 255), text)
        swatches.append((x + 7, y + 9, (r, g, b)))
        x += imgui.calc_text_size(text).x + 24
    return swatches
