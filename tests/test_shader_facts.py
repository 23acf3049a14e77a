"""One home for each fact the shaders share, with Python or with each other: these fail when a
copy drifts from its home or a new copy appears."""

from __future__ import annotations

import re

import numpy as np
import pytest

from app import ROOT, SHADER_DIR, views
from app.gl import shader_source
from app.params import MAX_BANDS
from app.passes import composite
from app.passes.composite import CompositePass
from app.passes.targets import float_texture

SHADERS = sorted(
    p.relative_to(SHADER_DIR).as_posix()
    for p in SHADER_DIR.rglob("*")
    if p.suffix in {".frag", ".vert", ".glsl"}
)
ENTRIES = [s for s in SHADERS if not s.startswith("lib/")]


def text(name: str) -> str:
    return (SHADER_DIR / name).read_text(encoding="utf-8")


def in_file_defaults(name: str) -> dict[str, str]:
    """NAME → the value of each ``#ifndef NAME`` / ``#define NAME value`` default in a shader."""
    pattern = (
        r"^[ \t]*#[ \t]*ifndef[ \t]+(\w+)[ \t]*\n[ \t]*#[ \t]*define[ \t]+\1[ \t]+(.*?)[ \t]*$"
    )
    return dict(re.findall(pattern, text(name), re.M))


def vec3_rows(glsl: str) -> list[tuple[float, ...]]:
    return [tuple(float(x) for x in r.split(",")) for r in re.findall(r"vec3\(([^)]*)\)", glsl)]


# --- view ids and the LOD palette: app/passes/composite.py is their home ---------------------


def test_view_id_defaults_in_composite_frag_match_python():
    defaults = in_file_defaults("composite.frag")
    expected = {composite.view_define(v): str(i) for v, i in composite.VIEWS.items()}
    assert {k: v for k, v in defaults.items() if k.startswith("VIEW_")} == expected
    # and the shader names no view that Python does not know
    assert set(re.findall(r"\bVIEW_[A-Z_]+\b", text("composite.frag"))) == set(expected)


def test_lod_palette_default_in_composite_frag_matches_python():
    src = text("composite.frag")
    m = re.search(r"LOD_PALETTE_DEFAULT\[\]\s*=\s*vec3\[\]\((.*?)\);", src, re.S)
    assert m, "composite.frag: const vec3 LOD_PALETTE_DEFAULT[] = vec3[](...);"
    assert vec3_rows(m.group(1)) == [tuple(c) for c in composite.LOD_PALETTE]
    assert in_file_defaults("composite.frag")["LOD_PALETTE"] == "LOD_PALETTE_DEFAULT"


def test_composite_defines_are_all_accepted_and_carry_the_palette():
    defs = composite.defines()
    src = shader_source.load("composite.frag", defs)  # an unknown name would raise
    assert set(defs) <= src.overridable
    assert vec3_rows(defs["LOD_PALETTE"]) == [tuple(c) for c in composite.LOD_PALETTE]


def test_lod_palette_covers_every_band_and_the_legend_derives_from_it():
    assert len(composite.LOD_PALETTE) >= MAX_BANDS
    assert len(views.LOD_PALETTE) == len(composite.LOD_PALETTE)
    for swatch, rgb in zip(views.LOD_PALETTE, composite.LOD_PALETTE, strict=True):
        assert all(isinstance(b, int) for b in swatch)
        assert np.abs(np.array(swatch) - 255.0 * np.array(rgb)).max() <= 0.5


def srgb_encode(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, 1.0)
    return np.where(c < 0.0031308, 12.92 * c, 1.055 * c ** (1.0 / 2.4) - 0.055)


def test_lod_view_shows_the_python_palette(ctx, programs):
    """The composite pass, fed b·spb samples in pixel b − 1, draws LOD_PALETTE[b − 1]."""
    bands = len(composite.LOD_PALETTE)
    params = {"s": 2 * bands, "max_bands": bands, "albedo": 1.0}  # 2 samples per band
    size = (bands, 1)
    position = np.zeros((1, bands, 4), np.float32)
    position[..., 2:] = (-1.0, 1.0)  # geometry at z = −1 everywhere
    normal = np.zeros((1, bands, 4), np.float32)
    normal[..., 2] = 1.0
    spp = (2.0 * np.arange(1, bands + 1, dtype=np.float32)).reshape(1, bands, 1)
    ones = np.ones((1, bands, 2), np.float32)
    textures = {}
    for name, data in (("pos", position), ("nrm", normal), ("spp", spp), ("ao", ones)):
        textures[name] = float_texture(ctx, size, data.shape[-1])
        textures[name].write(data.tobytes())
    previous = ctx.fbo
    cp = CompositePass(ctx, programs)
    try:
        img = cp.run(
            "lod",
            ao_raw=textures["ao"],
            ao_filtered=textures["ao"],
            position=textures["pos"],
            normal=textures["nrm"],
            spp=textures["spp"],
            guard=0,
            camera_to_world=np.eye(3),
            params=params,
        )
    finally:
        cp.release()
        for t in textures.values():
            t.release()
        previous.use()
    expected = np.round(255.0 * srgb_encode(np.array(composite.LOD_PALETTE)))
    assert np.abs(img[0].astype(float) - expected).max() <= 1.0


# --- guards, noise and libraries: each in one lib file ---------------------------------------

# A pattern that only its home file may contain: the frame test, the finiteness test and its
# sentinel, the per-pixel rotation hash.
ONE_HOME = [
    (r"lessThan\(\s*\w+\s*,\s*ivec2\(0\)\s*\)", "lib/frame.glsl"),
    (r"\b3(\.0*)?e\+?38\b", "lib/finite.glsl"),
    (r"\bisnan\(|\bisinf\(", "lib/finite.glsl"),
    (r"\(3 \* \w+\.x\) \^", "lib/noise.glsl"),
]


@pytest.mark.parametrize("pattern,home", ONE_HOME, ids=[h for _, h in ONE_HOME])
def test_each_guard_has_one_home(pattern, home):
    holders = [s for s in SHADERS if re.search(pattern, text(s))]
    assert set(holders) <= {home}, f"{pattern!r} belongs in {home}, found in {holders}"


def test_an_algorithm_library_is_included_only_by_its_own_shader():
    for entry in ENTRIES:
        for inc in re.findall(r'^\s*#\s*include\s+"lib/(\w+)_core\.glsl"', text(entry), re.M):
            assert entry == f"{inc}.frag", f"{entry} includes lib/{inc}_core.glsl"


# --- documentation the house rules ask of every shader ---------------------------------------


@pytest.mark.parametrize("name", SHADERS)
def test_every_uniform_has_a_trailing_comment(name):
    for i, line in enumerate(text(name).splitlines(), start=1):
        if re.match(r"\s*uniform\s", line):
            assert re.search(r";\s*//\s*\S.*\S", line), f"{name}:{i}: symbol, meaning, unit, range"


def test_citations_name_the_doc():
    files = [SHADER_DIR / s for s in SHADERS]
    files += sorted((ROOT / "app" / "passes").glob("*.py")) + sorted(
        (ROOT / "app" / "gl").glob("*.py")
    )
    for f in files:
        body = f.read_text(encoding="utf-8")
        for m in re.finditer("§", body):
            assert body[: m.start()].endswith("docs/algorithms.md "), f"{f}: docs/algorithms.md §n"
