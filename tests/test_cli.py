"""The aostudio command line: render to .png/.npy, camera options, clear errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from app import ROOT, cli
from app.gl import context
from app.gl.context import GLUnavailable

from conftest import sample_scene

HELMET = sample_scene("SciFiHelmet")
TOYCAR = sample_scene("ToyCar")


def run(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_render_npy_is_cropped_top_down_float32(gl, tmp_path, capsys):
    out = tmp_path / "a.npy"
    code, stdout, _ = run(
        ["render", HELMET, "--size", "96x54", "--view", "raw", "--out", out], capsys
    )
    assert code == 0 and str(out) in stdout
    assert "r = " in stdout and "m (3 % of the" in stdout
    a = np.load(out)
    assert a.dtype == np.float32 and a.shape == (54, 96)
    assert np.isfinite(a).all() and a.min() >= 0 and a.max() <= 1 and a.min() < 0.9


def test_render_png_views_and_sheet(gl, tmp_path, capsys):
    for view in ("env", "raw", "filtered", "lit", "lod", "full", "sheet"):
        out = tmp_path / f"{view}.png"
        code, _, err = run(
            ["render", HELMET, "--size", "64x36", "--view", view, "--out", out], capsys
        )
        assert code == 0, err
        w, h = Image.open(out).size
        if view in ("env", "raw", "filtered", "lit"):
            assert (w, h) == (64, 36)
        elif view == "full":
            assert (w, h) == (64 + 2, 36 + 2)  # g = round(20·36/720) = 1 px per side
        else:
            assert w >= 64 and h > 36


def test_png_and_npy_agree_and_row_zero_is_the_top(gl, tmp_path, capsys):
    """Looking down at the top of the helmet from above: the .npy and the raw .png agree."""
    npy, png = tmp_path / "a.npy", tmp_path / "a.png"
    common = ["render", HELMET, "--size", "80x45", "--look-from", "0,6,2", "--look-at", "0,0,0"]
    assert run([*common, "--view", "raw", "--out", npy], capsys)[0] == 0
    assert run([*common, "--view", "raw", "--out", png], capsys)[0] == 0
    a = np.load(npy)
    img = np.asarray(Image.open(png).convert("L")).astype(np.float64) / 255.0
    srgb = np.where(a <= 0.0031308, 12.92 * a, 1.055 * np.power(a, 1 / 2.4) - 0.055)
    assert np.abs(srgb - img).max() < 2.5 / 255


def test_camera_options(gl, tmp_path, capsys):
    out = tmp_path / "a.npy"
    assert run(["render", TOYCAR, "--camera", "3", "--size", "48x27", "--out", out], capsys)[0] == 0
    code, _, err = run(["render", TOYCAR, "--camera", "8", "--out", out], capsys)
    assert code == 2 and "--camera 8" in err and "0..7" in err
    code, _, err = run(["render", HELMET, "--look-at", "0,0,0", "--out", out], capsys)
    assert code == 2 and "--look-at needs --look-from" in err
    a = tmp_path / "fov30.npy"
    b = tmp_path / "fov60.npy"
    assert run(["render", HELMET, "--fov", "30", "--size", "48x27", "--out", a], capsys)[0] == 0
    assert run(["render", HELMET, "--fov", "60", "--size", "48x27", "--out", b], capsys)[0] == 0
    assert not np.array_equal(np.load(a), np.load(b))


@pytest.mark.parametrize(
    "extra,message",
    [
        (["--set", "rho=1"], "unknown parameter 'rho'; valid names: r, sigma"),
        (["--set", "r=-1"], "r = -1: must be"),
        (["--set", "s=abc"], "s = 'abc': must be an integer"),
        (["--set", "sigma"], "expected NAME=VALUE"),
        (["--view", "env", "--out", "x.npy"], "choose raw, filtered or lod"),
        (["--out", "x.jpg"], "must be .png or .npy"),
    ],
)
def test_bad_arguments_are_one_line_errors(gl, tmp_path, capsys, extra, message):
    argv = ["render", HELMET, "--size", "32x18"]
    if "--out" not in extra:
        argv += ["--out", tmp_path / "a.png"]
    code, _, err = run(argv + extra, capsys)
    assert code == 2
    assert message in err and "Traceback" not in err


def test_bad_scene_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "broken.glb"
    bad.write_text("not a glb")
    code, _, err = run(["render", bad, "--out", tmp_path / "a.png"], capsys)
    assert code == 2 and str(bad) in err and "Traceback" not in err


def test_set_changes_the_render_and_sigma_zero_is_white(gl, tmp_path, capsys):
    out = tmp_path / "a.npy"
    assert (
        run(["render", HELMET, "--size", "64x36", "--set", "sigma=0", "--out", out], capsys)[0] == 0
    )
    assert np.all(np.load(out) == 1.0)


def test_missing_egl_is_one_paragraph_naming_the_packages(monkeypatch, tmp_path, capsys):
    def fail(**_kw):
        raise Exception("libEGL.so: cannot open shared object file")

    monkeypatch.setattr(context.moderngl, "create_context", fail)
    with pytest.raises(GLUnavailable) as info:
        context.create_context()
    text = str(info.value)
    assert "libegl1" in text and "libegl-mesa0" in text and "libgl1-mesa-dri" in text
    assert "\n" not in text
    code, _, err = run(["render", HELMET, "--size", "32x18", "--out", tmp_path / "a.png"], capsys)
    assert code == 2 and "apt-get install" in err and "Traceback" not in err


def test_console_entry_point_runs(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "app.cli", "params"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert proc.returncode == 0
    assert "sigma" in proc.stdout and "px at 720p" in proc.stdout
