"""compare, bench and render --algo from the command line: well-formed outputs and values."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from app import cli
from app.algorithms import ALGOS

from conftest import sample_scene

HELMET = sample_scene("SciFiHelmet")


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))


def test_compare_writes_sheet_error_maps_and_metrics(gl, tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = [
        "compare",
        str(HELMET),
        "--size",
        "96x54",
        "--rays",
        "16",
        "--calibration-rays",
        "8",
        "--repeat",
        "1",
        "--out",
        str(out),
    ]
    assert cli.main(argv) == 0
    stdout = capsys.readouterr().out
    for name in (
        "sheet.png",
        "reference.png",
        "error_alchemy.png",
        "error_vo.png",
        "error_hbao.png",
        "metrics.json",
    ):
        assert (out / name).is_file(), name
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc["methods"]) == set(ALGOS)
    for name, m in doc["methods"].items():
        for key in ("rmse", "mae", "signed_error", "psnr", "ssim"):
            assert isinstance(m[key], float) and np.isfinite(m[key]), (name, key)
        assert 0 <= m["rmse"] <= 1 and -1 <= m["signed_error"] <= 1 and m["ssim"] <= 1
        assert m["calibrated"]["gain"] > 0
        assert m["time_ms"]["ao"]["median_ms"] > 0 and m["time_ms"]["filter"]["median_ms"] > 0
        assert name in stdout
    w, h = Image.open(out / "sheet.png").size
    assert w > 6 * 96 and h > 3 * 54


def test_render_every_algo_to_npy(gl, tmp_path, capsys):
    maps = {}
    for algo in ("alchemy", "vo", "hbao", "reference"):
        out = tmp_path / f"{algo}.npy"
        argv = [
            "render",
            str(HELMET),
            "--size",
            "128x72",
            "--algo",
            algo,
            "--rays",
            "16",
            "--out",
            str(out),
        ]
        assert cli.main(argv) == 0, capsys.readouterr().err
        a = np.load(out)
        assert a.shape == (72, 128) and a.dtype == np.float32
        assert np.isfinite(a).all() and a.min() >= 0 and a.max() <= 1
        assert a.min() < 0.95, f"{algo} should see some occlusion"
        maps[algo] = a
    assert not np.array_equal(maps["alchemy"], maps["vo"])
    assert not np.array_equal(maps["vo"], maps["hbao"])
    code = cli.main(
        ["render", str(HELMET), "--algo", "vo", "--view", "lod", "--out", str(tmp_path / "x.png")]
    )
    assert code == 2 and "LOD is Alchemy's" in capsys.readouterr().err


def test_bench_json_contract(gl, capsys):
    argv = [
        "bench",
        str(HELMET),
        "--size",
        "64x36",
        "--algo",
        "alchemy,hbao",
        "--repeat",
        "2",
        "--json",
    ]
    assert cli.main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["size"] == [64, 36] and doc["renderer"] and doc["timing"] == "wall+finish"
    assert set(doc["passes"]) == {
        "gbuffer",
        "alchemy.ao",
        "alchemy.filter",
        "hbao.ao",
        "hbao.filter",
    }
    for t in doc["passes"].values():
        assert 0 < t["min_ms"] <= t["median_ms"] <= t["max_ms"]
        assert isinstance(t["io_words_per_pixel"], float) and t["io_words_per_pixel"] > 0
    p = doc["passes"]
    # every AO pixel reads its z and writes (A, z) and spp; the filter reads and writes (a, z)
    # on both axes; the G-buffer writes 3 words where it covers
    assert p["alchemy.ao"]["io_words_per_pixel"] >= 4 and p["hbao.ao"]["io_words_per_pixel"] >= 4
    assert p["alchemy.filter"]["io_words_per_pixel"] >= 8
    assert 0 < p["gbuffer"]["io_words_per_pixel"] <= 3


def test_bench_rejects_unknown_algo(capsys):
    assert cli.main(["bench", "--algo", "ssao"]) == 2
    assert "choose from alchemy, vo, hbao" in capsys.readouterr().err
