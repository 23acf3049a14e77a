"""Shader source assembly (pure text) and compilation of every program for every define set."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from app.gl import shader_source
from app.gl.programs import ShaderCompileError
from app.gl.shader_source import ShaderSourceError
from app.params import Params
from app.passes import alchemy, bilateral, composite


def reader(files):
    def read(path):
        try:
            return files[path]
        except KeyError:
            raise FileNotFoundError(path) from None

    return read


def test_defines_go_after_version_and_keep_line_numbers():
    files = {
        "a.frag": "#version 330 core\n#ifndef N\n#define N 3\n#endif\nint x = N;\n",
    }
    src = shader_source.load("a.frag", {"N": 7}, reader=reader(files))
    lines = src.text.splitlines()
    assert lines[0] == "#version 330 core"
    assert lines[1] == "#define N 7"
    assert lines[2] == "#line 2 0"
    assert src.overridable == {"N"}


def test_zero_and_false_override_the_default():
    files = {"a.frag": "#version 330 core\n#ifndef N\n#define N 3\n#endif\n"}
    assert "#define N 0" in shader_source.load("a.frag", {"N": 0}, reader=reader(files)).text
    assert "#define N 0" in shader_source.load("a.frag", {"N": False}, reader=reader(files)).text


def test_a_text_define_goes_in_verbatim():
    files = {"a.frag": "#version 330 core\n#ifndef T\n#define T vec3[](vec3(1.0))\n#endif\n"}
    value = shader_source.vec3_array([(0.1, 1, 2.5), (0, 0, 0)])
    assert value == "vec3[](vec3(0.1, 1.0, 2.5), vec3(0.0, 0.0, 0.0))"
    src = shader_source.load("a.frag", {"T": value}, reader=reader(files))
    assert src.text.splitlines()[1] == f"#define T {value}"


def test_unknown_define_raises():
    files = {"a.frag": "#version 330 core\n#ifndef N\n#define N 3\n#endif\n"}
    with pytest.raises(ShaderSourceError, match="unknown define"):
        shader_source.load("a.frag", {"M": 1}, reader=reader(files))


def test_includes_once_with_line_markers():
    files = {
        "a.frag": (
            '#version 330 core\n#include "lib/x.glsl"\n#include "lib/x.glsl"\nvoid main(){}\n'
        ),
        "lib/x.glsl": "float x() { return 1.0; }\n",
    }
    src = shader_source.load("a.frag", reader=reader(files))
    assert src.text.count("float x()") == 1
    assert "#line 1 1" in src.text  # start of lib/x.glsl, source-string 1
    assert "#line 3 0" in src.text  # back in a.frag after the include
    assert src.files == ["a.frag", "lib/x.glsl"]
    assert src.describe_error("1:1(5): error") == "lib/x.glsl:1(5): error"


def test_circular_include_is_an_error_not_a_hang():
    files = {
        "a.frag": '#version 330 core\n#include "b.glsl"\n',
        "b.glsl": '#include "c.glsl"\n',
        "c.glsl": '#include "b.glsl"\n',
    }
    # include-once stops the cycle; a self-recursive chain of distinct files hits the cap
    src = shader_source.load("a.frag", reader=reader(files))
    assert src.files == ["a.frag", "b.glsl", "c.glsl"]
    deep = {"a.frag": '#version 330 core\n#include "f0"\n'}
    for i in range(20):
        deep[f"f{i}"] = f'#include "f{i + 1}"\n'
    with pytest.raises(ShaderSourceError, match="nested deeper"):
        shader_source.load("a.frag", reader=reader(deep))


def test_missing_file_and_version_rules():
    with pytest.raises(ShaderSourceError, match="not found"):
        shader_source.load("nope.frag", reader=reader({}))
    with pytest.raises(ShaderSourceError, match="#version"):
        shader_source.load("a.frag", reader=reader({"a.frag": "void main(){}\n"}))


def test_real_shaders_declare_their_uniforms():
    src = shader_source.load("alchemy.frag")
    assert {"u_sigma", "u_k", "u_beta", "u_epsilon", "u_r", "u_spiral", "u_ray"} <= src.uniforms
    assert {"SAMPLES", "MAX_BANDS", "LOD", "FETCH_ONLY"} <= src.overridable


ALCHEMY_SETS = [
    Params({"s": s, "max_bands": b, "lod": lod})
    for s, b, lod in itertools.product((1, 3, 4, 9, 12, 16, 32, 96), (1, 2, 3, 8), (False, True))
    if b <= s
]


@pytest.mark.parametrize("params", ALCHEMY_SETS, ids=lambda p: f"s{p.s}-B{p.max_bands}-{p.lod}")
def test_alchemy_compiles_for_every_define_set(programs, params):
    prog = programs.get("fullscreen.vert", "alchemy.frag", alchemy.defines(params))
    prog.set(alchemy.uniforms(params, 600.0, (64, 32)))
    # and the spiral steps fill the shader's array exactly (one per band count)
    assert prog.program["u_spiral"].array_length == params.max_bands


@pytest.mark.parametrize("radius", range(0, 9))
@pytest.mark.parametrize("normals", [False, True])
def test_bilateral_compiles_for_every_radius(programs, radius, normals):
    params = Params({"filter_radius": radius, "filter_normals": normals})
    prog = programs.get("fullscreen.vert", "bilateral.frag", bilateral.defines(params))
    prog.set(bilateral.uniforms(params, (64, 32), (1, 0), (1.0, 1.0, 0.0, 0.0)))
    # w_n is a define: with it off the shader reads no tap normals at all
    src = shader_source.load("bilateral.frag", bilateral.defines(params)).text
    assert ("#define FILTER_NORMALS 1" in src) is normals


@pytest.mark.parametrize(
    "fragment", ["alchemy.frag", "vo.frag", "hbao.frag", "bilateral.frag"], ids=str
)
def test_fetch_only_floors_compile(programs, fragment):
    """aostudio bench --floor's FETCH_ONLY variants of the AO passes and the filter."""
    prog = programs.get("fullscreen.vert", fragment, {"FETCH_ONLY": 1})
    # the floor still reads the normal, and the taps' z (or the AO texels)
    assert "t_normal" in prog.program
    assert ("t_ao" if fragment == "bilateral.frag" else "t_z") in prog.program


@pytest.mark.parametrize(
    "normals,depth,mask",
    list(itertools.product((0, 1), (0, 1, 2, 3), (0, 1))),
)
def test_gbuffer_compiles_for_every_define_set(programs, normals, depth, mask):
    programs.get(
        "gbuffer.vert",
        "gbuffer.frag",
        {"NORMALS": normals, "DEPTH_MODE": depth, "ALPHA_MASK": mask},
    )


def test_composite_compiles(programs):
    programs.get("fullscreen.vert", "composite.frag")
    programs.get("fullscreen.vert", "composite.frag", composite.defines())


def test_compile_error_names_the_file(ctx, tmp_path):
    from app import SHADER_DIR
    from app.gl.programs import ProgramCache

    (tmp_path / "lib").mkdir()
    for name in ("lib/depth.glsl", "fullscreen.vert"):
        (tmp_path / name).write_text((SHADER_DIR / name).read_text())
    (tmp_path / "bad.frag").write_text(
        '#version 330 core\n#include "lib/depth.glsl"\nout vec4 o;\nvoid main() { o = x; }\n'
    )
    cache = ProgramCache(ctx, root=tmp_path)
    with pytest.raises(ShaderCompileError, match=r"bad\.frag:4"):
        cache.get("fullscreen.vert", "bad.frag")


def test_array_literal_types_from_the_values():
    assert shader_source.array_literal([1, 0.5, 2e-9]) == "float[](1.0, 0.5, 2e-09)"
    pairs = shader_source.array_literal([(1, 2), (0.25, -3)])
    assert pairs == "vec2[](vec2(1.0, 2.0), vec2(0.25, -3.0))"
    rows = shader_source.array_literal(np.eye(4, dtype=np.float32)[:2])
    assert rows == "vec4[](vec4(1.0, 0.0, 0.0, 0.0), vec4(0.0, 1.0, 0.0, 0.0))"
    for bad in ([], [(1, 2), (3,)], [(1,)], [(1, 2, 3, 4, 5)]):
        with pytest.raises(ValueError):
            shader_source.array_literal(bad)
