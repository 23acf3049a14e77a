"""One home for each fact the shaders share, with Python or with each other: these fail when a
copy drifts from its home or a new copy appears."""

from __future__ import annotations

import re

import numpy as np
import pytest

from app import ROOT, SHADER_DIR, views
from app.gl import shader_source
from app.params import MAX_BANDS
from app.passes import camera_space, composite
from app.passes.camera_space import write_camera_space
from app.passes.composite import CompositePass
from app.passes.targets import float_texture, normal_texture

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
        # the swatch is the colour the LOD view shows: the linear value, sRGB-encoded
        assert np.abs(np.array(swatch) - 255.0 * srgb_encode(np.array(rgb))).max() <= 0.5


def srgb_encode(c: np.ndarray) -> np.ndarray:
    c = np.clip(c, 0.0, 1.0)
    return np.where(c < 0.0031308, 12.92 * c, 1.055 * c ** (1.0 / 2.4) - 0.055)


def test_lod_view_shows_the_python_palette(ctx, programs):
    """The composite pass, fed b·spb samples in pixel b − 1, draws LOD_PALETTE[b − 1]."""
    bands = len(composite.LOD_PALETTE)
    params = {"s": 2 * bands, "max_bands": bands, "albedo": 1.0}  # 2 samples per band
    size = (bands, 1)
    z = np.full((1, bands, 1), -1.0, np.float32)  # geometry at z = −1 everywhere
    spp = (2.0 * np.arange(1, bands + 1, dtype=np.float32)).reshape(1, bands, 1)
    ones = np.ones((1, bands, 2), np.float32)
    textures = {}
    for name, data in (("z", z), ("spp", spp), ("ao", ones)):
        textures[name] = float_texture(ctx, size, data.shape[-1])
        textures[name].write(data.tobytes())
    textures["nrm"] = normal_texture(ctx, size)
    normal = np.tile(np.array([0.0, 0.0, 1.0], np.float32), (1, bands, 1))
    write_camera_space(textures["z"], textures["nrm"], np.repeat(z, 3, -1), normal)
    previous = ctx.fbo
    cp = CompositePass(ctx, programs)
    try:
        img = cp.run(
            "lod",
            ao_raw=textures["ao"],
            ao_filtered=textures["ao"],
            z=textures["z"],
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

# A pattern that only its home file may contain: the frame test (signed or unsigned), the
# finiteness test and its sentinel, the per-pixel rotation hash.
ONE_HOME = [
    (r"lessThan\(\s*\w+\s*,\s*ivec2\(0\)\s*\)", "lib/frame.glsl"),
    (r"\buvec2\(\s*\w+\s*\)\s*,\s*uvec2\(|\buint\([^()]*\)\s*>=\s*uint\(", "lib/frame.glsl"),
    (r"\b3(\.0*)?e\+?38\b", "lib/finite.glsl"),
    (r"\bisnan\(|\bisinf\(", "lib/finite.glsl"),
    (r"\(3 \* \w+\.x\) \^", "lib/noise.glsl"),
]


@pytest.mark.parametrize(
    "pattern,home", ONE_HOME, ids=[f"{h}-{i}" for i, (_, h) in enumerate(ONE_HOME)]
)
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


# --- the lean G-buffer: octahedral normals and points rebuilt from z, shared with Python -----


def test_octahedral_normals_round_trip_within_the_16_bit_step():
    """lib/normal.glsl and app/passes/camera_space.py: a unit normal stored as two 16-bit
    values comes back within 6e-5 per component (the step is 1/32767; measured: median 1.8e-5,
    max 5.6e-5), the axes exactly, both hemispheres."""
    rng = np.random.default_rng(7)
    n = rng.normal(size=(20000, 3))
    axes = np.array([(0, 0, 1), (0, 0, -1), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0)])
    n = np.concatenate([axes, n / np.linalg.norm(n, axis=1, keepdims=True)]).astype(np.float32)
    stored = np.round(camera_space.oct_encode(n) * 65535.0).astype(np.uint16)
    back = camera_space.oct_decode(stored.astype(np.float32) / np.float32(65535.0))
    err = np.abs(back - n).max(1)
    assert err.max() < 6e-5, err.max()
    assert err[: len(axes)].max() < 1e-6, "the axes and f = 0 are exact"
    assert (n[:, 2] < 0).sum() > 5000, "the lower hemisphere is covered too"


def test_gbuffer_stores_z_and_the_normal_the_shaders_rebuild(make_pipeline):
    """gbuffer.frag writes z (R32F, 0 on sky) and the octahedral normal (RG16); the points
    read_gbuffer rebuilds from z lie on the plane that was drawn, its normals within the 16-bit
    step of the plane's."""
    from app.params import Params
    from app.synthetic import flat_plane

    scene, cam = flat_plane()
    pipe = make_pipeline(scene, (160, 90), Params({"r": 0.5}))
    pipe.render(cam)
    assert pipe.gbuffer.z.components == 1 and pipe.gbuffer.z.dtype == "f4"
    assert pipe.gbuffer.normal.components == 2 and pipe.gbuffer.normal.dtype == "nu2"
    pos, nrm = pipe.read_gbuffer()
    geo = pos[..., 3] != 0
    assert geo.mean() > 0.3
    assert np.all(pos[~geo] == 0) and np.all(nrm[~geo] == 0)
    inv = np.linalg.inv(pipe.frame.view)
    world = pos[..., :3][geo] @ inv[:3, :3].T + inv[:3, 3]
    assert np.abs(world[:, 1]).max() < 1e-6 * np.abs(pos[..., 2][geo]).max() * 10
    n_world = nrm[..., :3][geo] @ inv[:3, :3].T
    assert np.abs(n_world - [0, 1, 0]).max() < 6e-5


# --- tables passed in as constant arrays: app/derived.py and app/passes/vo.py are their homes --


def numbers(glsl: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+\.\d*(?:[eE][-+]?\d+)?", glsl)]


def test_filter_gauss_default_is_the_default_radius_weights():
    from app.derived import gauss_weights

    defaults = in_file_defaults("bilateral.frag")
    radius = int(defaults["FILTER_RADIUS"])
    # rel 1e-8: the 9 digits written, whatever libm's last bit did to the exp behind them
    assert numbers(defaults["FILTER_GAUSS"]) == pytest.approx(gauss_weights(radius), rel=1e-8)
    assert "u_gauss" not in text("bilateral.frag")  # one home: no uniform copy beside it


def test_vo_disk_default_is_the_default_count_disk():
    from app.passes.vo import disk_samples

    defaults = in_file_defaults("vo.frag")
    disk = disk_samples(int(defaults["VO_SAMPLES"]))
    got = np.array(numbers(defaults["VO_DISK"]), np.float32).reshape(-1, 2)
    # within a float32 step or two: libm's last bit in the cos and sin behind them may differ
    np.testing.assert_allclose(got, disk, rtol=0, atol=2.5e-7)
    assert "u_disk" not in text("vo.frag")


@pytest.mark.parametrize("radius", [0, 1, 3, 6, 8])
def test_bilateral_defines_carry_the_weights_of_their_radius(radius, ctx):
    from app.derived import gauss_weights
    from app.gl.programs import ProgramCache
    from app.params import Params
    from app.passes import bilateral

    defs = bilateral.defines(Params().replace(filter_radius=radius))
    assert numbers(defs["FILTER_GAUSS"]) == gauss_weights(radius)
    src = shader_source.load("bilateral.frag", defs)  # every name accepted
    assert f"#define FILTER_GAUSS {defs['FILTER_GAUSS']}" in src.text
    ProgramCache(ctx).get("fullscreen.vert", "bilateral.frag", defs)  # and it compiles


# --- a uniform's stated range is its parameter's range ---------------------------------------
_SUPERSCRIPT = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")


def _number(text: str) -> float:
    """'10⁶' → 1e6, '10⁻¹²' → 1e-12, '80°' → 80, '1e-12' → 1e-12."""
    t = text.strip().rstrip("°").strip()
    m = re.fullmatch(r"10([⁰¹²³⁴⁵⁶⁷⁸⁹⁻]+)", t)
    return 10.0 ** int(m.group(1).translate(_SUPERSCRIPT)) if m else float(t)


def _stated_range(shader: str, uniform: str):
    """(lo, hi, lo_open) of the last [a, b] or (a, b] in the uniform's trailing comment."""
    for line in text(shader).splitlines():
        m = re.match(rf"\s*uniform\s+\w+\s+{uniform};\s*//(.*)", line)
        if m:
            found = re.findall(r"([\[(])\s*([^,\[\]()]+?)\s*,\s*([^,\[\]()]+?)\s*\]", m.group(1))
            if not found:
                return None
            left, lo, hi = found[-1]
            return _number(lo), _number(hi), left == "("
    raise AssertionError(f"{shader}: no uniform {uniform}")


def _uniform_of(algo, param):
    """The uniform of ``algo``'s pass that carries ``param`` as is (or in radians for °): the
    one that equals the parameter at two different values of it."""
    import math

    from app.algorithms import REGISTRY
    from app.params import Params

    p_obj = REGISTRY[algo].pass_class(None, None)
    p_obj.size = (64, 32)
    values = (param.hi, (param.lo + param.hi) / 2.0)
    runs = [
        p_obj.uniforms(Params().replace(**{param.name: v}), 100.0, (1.0, 1.0, -1.0, -1.0), 1.0)
        for v in values
    ]
    for name, v0 in runs[0].items():
        if not isinstance(v0, float):
            continue
        got = [r[name] for r in runs]
        for scale in (1.0, math.radians(1.0) if param.unit == "°" else None):
            if scale and all(
                math.isclose(g, scale * v, rel_tol=1e-12) for g, v in zip(got, values, strict=True)
            ):
                return name, scale != 1.0
    return None, False


def _uniform_params():
    from app.algorithms import REGISTRY

    out = []
    for a in REGISTRY.values():
        for p in a.params:
            # ("px at 720p" entries reach the shader scaled to the frame's height.)
            if (
                p.kind == "uniform"
                and p.type is float
                and p.hi is not None
                and "720p" not in p.unit
            ):
                out.append((a.name, p))
    return out


@pytest.mark.parametrize("algo,param", _uniform_params(), ids=lambda x: getattr(x, "name", x))
def test_uniform_comments_state_the_tables_range(algo, param):
    """The uniform comments of alchemy.frag, vo.frag, hbao.frag and gtao.frag state each
    parameter's range as app/params.py has it (issue: r ≤ 1e6, ε ≤ 1e12, R ≥ 1e-6 drifted)."""
    from app.algorithms import REGISTRY

    uniform, _ = _uniform_of(algo, param)
    if uniform is None:
        pytest.skip(f"{param.name} reaches the shader transformed (no uniform carries it as is)")
    shader = REGISTRY[algo].pass_class.fragment
    stated = _stated_range(shader, uniform)
    assert stated is not None, f"{shader}: {uniform} states no range"
    lo, hi, lo_open = stated
    assert (lo, hi, lo_open) == (param.lo, param.hi, param.lo_open), (
        f"{shader}: {uniform} says {'(' if lo_open else '['}{lo:g}, {hi:g}], the table "
        f"{param.range_text()}"
    )


def test_the_range_reader_reads_what_the_comments_write():
    assert _number("10⁶") == 1e6 and _number("10⁻¹²") == 1e-12 and _number("80°") == 80.0
    assert _number("1e-12") == 1e-12
