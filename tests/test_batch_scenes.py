"""sweep --scenes and tune --scenes: one scene per task on the batch executor (app/batch), in
process and on a local Dask cluster of 2 workers. The errors per point must not depend on
where a scene ran; timings are not compared (tests never assert on time). Tiny: 64x36, two
repository scenes, a 2-value grid, 8 rays."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app import ASSET_DIR
from app.cli import main

# SampleBuilding and SciFiHelmet: a 33 m building and a 4.5 m helmet.
GLOB = str(ASSET_DIR / "scenes" / "S[ac]*" / "*.gltf")
NAMES = ("SampleBuilding", "SciFiHelmet")
SIZE = ["--size", "64x36", "--rays", "8"]
SWEEP = [*SIZE, "--algo", "alchemy,vo", "--grid", "s=4,8", "--calibration-rays", "4"]
SWEEP += ["--rounds", "2"]
TUNE = [*SIZE, "--target-error", "0.2", "--views", "1", "--rounds", "2", "--max-evals", "4"]
TUNE += ["--space", "s=4,8", "--space", "max_bands=2"]


@pytest.fixture
def cache(tmp_path, monkeypatch):
    # The workers get AOSTUDIO_* from the client (app/batch/executor.py): one cache for all.
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))


def load(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def point_errors(points_json: Path) -> dict:
    """(algo, settings) → RMSE as shipped, and calibrated, of every point of one scene."""
    doc = load(points_json)
    return {
        (p["algo"], json.dumps(p["settings"], sort_keys=True)): (
            p["shipped"]["rmse"],
            p["calibrated"]["rmse"],
        )
        for p in doc["points"]
    }


def same_errors(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        assert a[key] == pytest.approx(b[key], abs=1e-6), key


def test_sweep_over_a_library_on_two_workers_matches_in_process(tmp_path, cache):
    pytest.importorskip("distributed")
    one, two, single = tmp_path / "one", tmp_path / "two", tmp_path / "single"
    assert main(["sweep", "--scenes", GLOB, *SWEEP, "--out", str(one), "--workers", "1"]) == 0
    assert main(["sweep", "--scenes", GLOB, *SWEEP, "--out", str(two), "--workers", "2"]) == 0
    scene = ASSET_DIR / "scenes" / "SciFiHelmet" / "SciFiHelmet.gltf"
    assert main(["sweep", str(scene), *SWEEP, "--out", str(single)]) == 0
    for name in NAMES:
        errors = point_errors(one / name / "points.json")
        assert len(errors) == 3  # alchemy s=4, s=8; vo (s is not VO's)
        same_errors(errors, point_errors(two / name / "points.json"))
        assert (two / name / "pareto.png").stat().st_size > 1000
        assert (two / name / "points.csv").read_text(encoding="utf-8").count("\n") == 4
    same_errors(
        point_errors(single / "points.json"), point_errors(one / "SciFiHelmet" / "points.json")
    )
    # Where the times were taken is recorded, per scene and in the index.
    for folder, workers in ((one, 1), (two, 2)):
        index = load(folder / "index.json")
        assert index["workers"] == workers and index["threads_per_worker"]
        assert [r["scene"] for r in index["rows"]] == list(NAMES)
        meta = load(folder / "SampleBuilding" / "points.json")
        assert meta["workers"] == workers and meta["lp_num_threads"]
        for row in index["rows"]:
            errors = point_errors(folder / row["scene"] / "points.json")
            assert row["front"], row  # every scene has a front
            for p in row["front"]:
                key = (p["algo"], json.dumps(p["settings"], sort_keys=True))
                assert p["error"] == pytest.approx(errors[key][0], abs=1e-9)
    assert "--workers 1" in load(two / "index.json")["timing"]  # absolute times: how to get them
    assert "--workers 1" not in load(one / "index.json")["timing"]
    page = (two / "index.html").read_text(encoding="utf-8")
    for name in NAMES:
        assert f'src="{name}/pareto.png"' in page
    md = (two / "index.md").read_text(encoding="utf-8")
    assert "LP_NUM_THREADS=" in md and "](SciFiHelmet/pareto.png)" in md


def evaluation_errors(report_json: Path) -> dict:
    return {
        json.dumps(e["settings"], sort_keys=True): e["error"]
        for e in load(report_json)["evaluations"]
        if e.get("error") is not None
    }


def test_tune_over_a_library_on_two_workers_matches_in_process(tmp_path, cache):
    pytest.importorskip("distributed")
    one, two = tmp_path / "one", tmp_path / "two"
    assert main(["tune", "--scenes", GLOB, *TUNE, "--out", str(one), "--workers", "1"]) == 0
    assert main(["tune", "--scenes", GLOB, *TUNE, "--out", str(two), "--workers", "2"]) == 0
    for name in NAMES:
        preset = load(two / f"tuned-{name}.json")
        assert preset["format"] and "alchemy" in json.dumps(preset)
        assert (two / f"tuned-{name}.shipped-tone.json").is_file()
        a = evaluation_errors(one / f"tuned-{name}.report.json")
        b = evaluation_errors(two / f"tuned-{name}.report.json")
        # Which settings the search visits may follow the timings; the ones both measured
        # score the same wherever they ran.
        shared = a.keys() & b.keys()
        assert shared
        for key in shared:
            assert a[key] == pytest.approx(b[key], abs=1e-6), (name, key)
    for folder, workers in ((one, 1), (two, 2)):
        summary = load(folder / "summary.json")
        assert summary["workers"] == workers
        assert [r["scene"] for r in summary["rows"]] == list(NAMES)
        for row in summary["rows"]:
            report = load(folder / row["preset"].replace(".json", ".report.json"))
            assert report["workers"] == workers and report["lp_num_threads"]
            fitted, shipped = row["answers"]
            assert fitted["rmse"] == pytest.approx(report["fitted"]["error"], abs=1e-9)
            assert shipped["settings"] == report["shipped"]["settings"]
            assert fitted["met"] and fitted["rmse"] <= 0.2
        md = (folder / "summary.md").read_text(encoding="utf-8")
        assert md.count("| SciFiHelmet |") == 2  # both answers of each scene


@pytest.mark.parametrize(
    "argv, words",
    [
        (["sweep", "--scenes", "nowhere/*.glb", "--grid", "s=4", "--out", "{o}"], "matches no"),
        (
            ["tune", "--scenes", "nowhere/*.glb", "--target-error", "0.1", "--out", "{o}"],
            "matches no",
        ),
        (["tune", "--scenes", GLOB, "--target-error", "0.1"], "give --out DIR"),
        (["sweep", "--grid", "s=4", "--workers", "2", "--out", "{o}"], "go with --scenes"),
        (
            ["tune", "--target-error", "0.1", "--workers", "2", "--out", "{o}/t.json"],
            "go with --scenes",
        ),
        (
            ["sweep", "--scenes", GLOB, "--grid", "s=4", "--workers", "0", "--out", "{o}"],
            "--workers 0",
        ),
    ],
)
def test_bad_library_input_is_one_line_exit_2(tmp_path, capsys, argv, words):
    argv = [a.replace("{o}", str(tmp_path / "out")) for a in argv]
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert words in err[0]
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_a_scene_that_cannot_be_read_is_named_and_the_rest_still_written(tmp_path, capsys, cache):
    lib = tmp_path / "lib"
    (lib / "bad").mkdir(parents=True)
    (lib / "bad" / "broken.gltf").write_text("{not json", encoding="utf-8")
    (lib / "good").symlink_to(ASSET_DIR / "scenes" / "SciFiHelmet")
    out = tmp_path / "out"
    glob_ = str(lib / "*" / "*.gltf")
    rc = main(
        [
            "sweep",
            "--scenes",
            glob_,
            *SWEEP,
            "--no-calibration",
            "--out",
            str(out),
            "--workers",
            "1",
        ]
    )
    assert rc == 1
    printed = capsys.readouterr().out
    assert "broken: failed:" in printed and "broken.gltf" in printed
    rows = {r["scene"]: r for r in load(out / "index.json")["rows"]}
    assert rows["broken"]["error"] and "broken.gltf" in rows["broken"]["error"]
    assert rows["SciFiHelmet"]["error"] is None and rows["SciFiHelmet"]["front"]
    assert (out / "SciFiHelmet" / "points.json").is_file() and not (out / "broken").exists()
    assert "not swept" in (out / "index.html").read_text(encoding="utf-8")
