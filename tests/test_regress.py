"""aostudio regress: record a baseline, check against it with the same, a changed and a broken
copy of the shaders, in process and on a local Dask cluster (tiny images, few cases)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from app import ASSET_DIR, DEFAULT_SCENE, SHADER_DIR
from app.cli import main

SCENES = (DEFAULT_SCENE, ASSET_DIR / "scenes" / "SciFiHelmet" / "SciFiHelmet.gltf")
# σ enters the estimator as 2σ/n (shaders/lib/alchemy_core.glsl); 2.4σ/n darkens Alchemy alone.
SIGMA_USE = "1.0 - (2.0 * sigma / float(n)) * sum"
SIGMA_CHANGED = "1.0 - (2.4 * sigma / float(n)) * sum"


def write_manifest(folder: Path, methods=("alchemy", "vo", "hbao"), extra: str = "") -> Path:
    scenes = "\n".join(f'[[scenes]]\npath = "{p.as_posix()}"' for p in SCENES)
    text = (
        f'format = "aostudio-regress"\nversion = 1\nsizes = ["64x36"]\n'
        f'methods = {json.dumps(list(methods))}\nviews = ["raw", "filtered"]\n'
        f'presets = ["default"]\n{extra}\n{scenes}\n'
        "[tolerance]\nrmse = 0.001\nmax_abs = 0.02\nthreshold = 0.01\nfraction = 0.001\n"
    )
    path = folder / "library.toml"
    path.write_text(text, encoding="utf-8")
    return path


def shaders_copy(folder: Path, edit) -> Path:
    dst = folder / "shaders"
    shutil.copytree(SHADER_DIR, dst)
    edit(dst)
    return dst


def report(folder: Path) -> dict:
    return json.loads((folder / "report.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """A manifest and its baseline, recorded in process with the shipped shaders."""
    root = tmp_path_factory.mktemp("regress")
    mp = pytest.MonkeyPatch()
    mp.setenv("AOSTUDIO_CACHE", str(root / "cache"))
    manifest = write_manifest(root)
    base = root / "baseline"
    rc = main(["regress", "record", str(manifest), "--out", str(base), "--workers", "1"])
    assert rc == 0
    yield root, manifest, base
    mp.undo()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))


def check_with_shaders(manifest, base, shaders, out, *options) -> int:
    """``aostudio regress check`` of ``manifest`` against ``base`` with the shader folder
    ``shaders``, into ``out``."""
    args = ["regress", "check", str(manifest), "--baseline", str(base), "--shaders", str(shaders)]
    return main([*args, "--out", str(out), *options])


def test_baseline_is_float_with_provenance(library):
    _, _, base = library
    doc = json.loads((base / "baseline.json").read_text(encoding="utf-8"))
    assert len(doc["units"]) == 6  # 2 scenes × 3 methods
    entry = doc["units"]["gear_stage/default/default/alchemy/64x36"]
    prov = entry["provenance"]
    assert len(prov["shader_hash"]) == 64 and prov["renderer"]
    assert prov["tool"]["tool"] == "alchemy-ao-studio" and prov["params"]["sigma"] > 0
    import numpy as np

    a = np.load(base / entry["files"]["raw"])
    assert a.dtype == np.float32 and a.shape == (36, 64)
    assert np.isfinite(a).all() and 0 <= a.min() and a.max() <= 1 and a.min() < 0.9


def test_same_shaders_pass_and_rerun_skips(library, capsys, tmp_path, cache):
    _, manifest, base = library
    out = tmp_path / "report"
    args = ["regress", "check", str(manifest), "--baseline", str(base), "--workers", "1"]
    assert main([*args, "--out", str(out)]) == 0
    doc = report(out)
    assert doc["summary"] == {"cases": 12, "pass": 12, "fail": 0, "error": 0, "missing": 0}
    assert all(c["rmse"] <= 1e-6 for c in doc["cases"])  # the same shaders re-rendered
    assert doc["rendered"] == 6 and doc["from_cache"] == 0
    # The same inputs again: every render comes from the cache.
    assert main([*args, "--out", str(out), "--force"]) == 0
    assert report(out)["from_cache"] == 6 and report(out)["rendered"] == 0
    assert "<table" in (out / "report.html").read_text(encoding="utf-8")


def test_changed_constant_fails_the_affected_cases_with_its_sign(library, capsys, tmp_path, cache):
    _, manifest, base = library

    def edit(d):
        core = d / "lib" / "alchemy_core.glsl"
        text = core.read_text(encoding="utf-8")
        assert SIGMA_USE in text
        core.write_text(text.replace(SIGMA_USE, SIGMA_CHANGED), encoding="utf-8")

    shaders = shaders_copy(tmp_path, edit)
    out = tmp_path / "report"
    capsys.readouterr()
    rc = check_with_shaders(manifest, base, shaders, out, "--workers", "1")
    assert rc == 1
    cases = {c["id"]: c for c in report(out)["cases"]}
    printed = capsys.readouterr().out
    for cid, c in cases.items():
        if "/alchemy/" in cid:
            assert c["status"] == "fail", cid
            assert c["signed"] < -1e-4, cid  # a larger σ darkens: new − baseline < 0
            assert f"FAIL {cid}:" in printed
            assert set(c["images"]) == {"baseline", "new", "diff"}
            assert (out / c["images"]["diff"]).is_file()
        else:
            assert c["status"] == "pass" and c["rmse"] <= 1e-6, cid
            assert cid not in printed


def test_shader_that_does_not_compile_is_a_named_failure(library, capsys, tmp_path, cache):
    _, manifest, base = library

    def edit(d):
        with open(d / "hbao.frag", "a", encoding="utf-8") as f:
            f.write("\nthis is not GLSL;\n")

    shaders = shaders_copy(tmp_path, edit)
    out = tmp_path / "report"
    capsys.readouterr()
    rc = check_with_shaders(manifest, base, shaders, out, "--workers", "1")
    assert rc == 1
    doc = report(out)
    printed = capsys.readouterr().out.splitlines()
    assert doc["summary"]["error"] == 4 and doc["summary"]["pass"] == 8
    for c in doc["cases"]:
        if "/hbao/" in c["id"]:
            assert c["status"] == "error" and c["error_kind"] == "shader"
            assert "hbao.frag" in c["error"] and "error" in c["error"].lower()
            line = next(x for x in printed if x.startswith(f"FAIL {c['id']}:"))
            assert "hbao.frag" in line and "error" in line
        else:
            assert c["status"] == "pass", c["id"]
    assert (out / "report.html").is_file()


def test_two_dask_workers_give_the_same_report(library, tmp_path, cache):
    pytest.importorskip("distributed")
    _, manifest, base = library

    def edit(d):
        core = d / "lib" / "alchemy_core.glsl"
        core.write_text(core.read_text("utf-8").replace(SIGMA_USE, SIGMA_CHANGED), "utf-8")

    shaders = shaders_copy(tmp_path, edit)
    docs = []
    for workers in ("1", "2"):
        out = tmp_path / f"report{workers}"
        rc = check_with_shaders(manifest, base, shaders, out, "--workers", workers, "--no-cache")
        assert rc == 1
        docs.append(report(out))
    one, two = docs
    assert "2 worker processes" in two["executor"] and two["rendered"] == 6
    assert one["summary"] == two["summary"]
    by_id = {c["id"]: c for c in two["cases"]}
    for c in one["cases"]:
        d = by_id[c["id"]]
        assert d["status"] == c["status"]
        for k in ("rmse", "max_abs", "fraction", "signed"):
            assert d[k] == pytest.approx(c[k], abs=1e-7), (c["id"], k)


def test_interrupt_leaves_the_baseline_untouched(library, tmp_path, cache, monkeypatch):
    _, manifest, base = library
    copy = tmp_path / "baseline"
    shutil.copytree(base, copy)
    before = {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    from app.batch import regress

    calls = []

    real = regress.render_unit

    def interrupted(task):  # Ctrl-C during the third render
        calls.append(task)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(regress, "render_unit", interrupted)
    args = ["regress", "record", str(manifest), "--out", str(copy), "--force", "--workers", "1"]
    assert main([*args, "--no-cache"]) == 130
    after = {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    assert after == before


@pytest.mark.parametrize(
    "extra, words",
    [
        ('sizes = ["64x0"]', ("sizes[0]", "64x0")),
        ('methods = ["ssao"]', ("methods[0]", "ssao")),
        ('presets = ["no-such-preset"]', ("presets[0]", "shipped profiles")),
        ('colour = "red"', ("colour", "unknown field")),
    ],
)
def test_bad_manifest_is_one_line_exit_2(tmp_path, capsys, extra, words, cache):
    text = write_manifest(tmp_path).read_text(encoding="utf-8")
    key = extra.split("=")[0].strip()
    lines = [x for x in text.splitlines() if not x.startswith(key + " =")]
    path = tmp_path / "bad.toml"
    path.write_text(extra + "\n" + "\n".join(lines) + "\n", encoding="utf-8")
    rc = main(["regress", "record", str(path), "--out", str(tmp_path / "b"), "--workers", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert str(path) in err[0] and all(w in err[0] for w in words), err[0]
    assert not (tmp_path / "b").exists()


def test_check_without_a_baseline_is_exit_2(tmp_path, capsys, cache):
    manifest = write_manifest(tmp_path)
    rc = main(
        ["regress", "check", str(manifest), "--baseline", str(tmp_path / "none")]
        + ["--out", str(tmp_path / "r"), "--workers", "1"]
    )
    err = capsys.readouterr().err
    assert rc == 2 and "--baseline" in err and "regress record" in err


def test_measure_gives_the_analytic_errors():
    import numpy as np

    from app.batch.manifest import Tolerance
    from app.batch.regress import measure

    base = np.full((10, 20), 0.5, np.float32)
    new = base.copy()
    new[:, :5] -= 0.04  # a quarter of the pixels 0.04 darker
    tol = Tolerance(rmse=0.01, max_abs=0.05, threshold=0.01, fraction=0.3)
    m, reasons = measure(new, base, tol)
    assert m["rmse"] == pytest.approx(0.04 * 0.5, abs=1e-6)  # sqrt(0.25 · 0.04²)
    assert m["max_abs"] == pytest.approx(0.04, abs=1e-6)
    assert m["fraction"] == pytest.approx(0.25)
    assert m["signed"] == pytest.approx(-0.01, abs=1e-6)
    assert (
        len(reasons) == 2 and reasons[0].startswith("RMSE 0.02 > 0.01") and "darker" in reasons[1]
    )
    assert measure(new, base, Tolerance(0.03, 0.05, 0.01, 0.3))[1] == []
    assert measure(new, base, Tolerance(0.03, 0.05, 0.01, 0.2))[1][0].startswith("25 % of pixels")
    assert "size" in measure(new[:5], base, tol)[1][0]


def test_tolerance_overrides_apply_in_order(tmp_path):
    from app.batch.manifest import load

    extra = ""
    path = write_manifest(tmp_path, methods=("alchemy", "hbao"), extra=extra)
    text = path.read_text(encoding="utf-8") + (
        '[[tolerance.cases]]\nmatch = "*/hbao/*"\nrmse = 0.01\n'
        '[[tolerance.cases]]\nmatch = "*/raw"\nrmse = 0.02\nmax_abs = 0.2\n'
    )
    path.write_text(text, encoding="utf-8")
    m = load(path)
    assert len(m.units) == 4 and len(m.case_ids) == 8
    t = m.tolerance_for("gear_stage/default/default/alchemy/64x36/filtered")
    assert (t.rmse, t.max_abs, t.threshold, t.fraction) == (0.001, 0.02, 0.01, 0.001)
    assert m.tolerance_for("gear_stage/default/default/hbao/64x36/filtered").rmse == 0.01
    t = m.tolerance_for("gear_stage/default/default/hbao/64x36/raw")
    assert (t.rmse, t.max_abs) == (0.02, 0.2)  # the later entry wins


def test_stability_over_a_library_on_two_workers_matches_one_scene_at_a_time(tmp_path, cache):
    """`stability --scenes GLOB` runs each scene as a task on the executor: the per-scene
    results are those of `stability SCENE` in process."""
    pytest.importorskip("distributed")
    only = ["--only", "scene d24", "--only", "β = 1", "--size", "48x27", "--large", "none"]
    glob_ = str(ASSET_DIR / "scenes" / "S[ac]*" / "*.gltf")  # SampleBuilding, SciFiHelmet
    lib = tmp_path / "lib"
    rc = main(["stability", "--scenes", glob_, *only, "--out", str(lib), "--workers", "2"])
    assert rc == 0
    index = (lib / "index.md").read_text(encoding="utf-8")
    for name in ("SampleBuilding", "SciFiHelmet"):
        assert f"[{name}]({name}/report.md)" in index
        one = tmp_path / name
        scene = next((ASSET_DIR / "scenes" / name).glob("*.gltf"))
        assert main(["stability", str(scene), *only, "--out", str(one)]) == 0
        a = json.loads((lib / name / "results.json").read_text(encoding="utf-8"))
        b = json.loads((one / "results.json").read_text(encoding="utf-8"))
        assert [(r["case"], r["algo"], r["verdict"]) for r in a] == [
            (r["case"], r["algo"], r["verdict"]) for r in b
        ]
        assert len(a) >= 2  # one case per method it applies to (app/algorithms.py)
        for r, s in zip(a, b, strict=True):
            assert r["a_mean"] == pytest.approx(s["a_mean"], abs=1e-6)
            assert r["a_min"] == pytest.approx(s["a_min"], abs=1e-6)


def test_a_json_manifest_makes_the_same_cases(tmp_path):
    import tomllib

    from app.batch.manifest import load

    toml_path = write_manifest(tmp_path)
    doc = tomllib.loads(toml_path.read_text(encoding="utf-8"))
    json_path = tmp_path / "library.json"
    json_path.write_text(json.dumps(doc), encoding="utf-8")
    a, b = load(toml_path), load(json_path)
    assert a.case_ids == b.case_ids and len(a.case_ids) == 12
    assert a.tolerance == b.tolerance


def test_a_damaged_baseline_is_exit_2(library, tmp_path, capsys, cache):
    _, manifest, base = library
    copy = tmp_path / "baseline"
    shutil.copytree(base, copy)
    (copy / "baseline.json").write_text("{not json", encoding="utf-8")
    rc = main(
        ["regress", "check", str(manifest), "--baseline", str(copy)]
        + ["--out", str(tmp_path / "r"), "--workers", "1"]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "baseline.json" in err[0] and "record" in err[0]


def test_chunks_cover_every_task_once_and_shrink_towards_the_end():
    from app.batch.regress import MAX_CHUNK, MIN_CHUNK, chunks

    for n, workers in [(288, 2), (1, 2), (7, 3), (1000, 4)]:
        parts = chunks(list(range(n)), workers)
        assert [t for p in parts for t in p] == list(range(n))  # in order, each once
        sizes = [len(p) for p in parts]
        assert all(a >= b for a, b in zip(sizes, sizes[1:], strict=False)), sizes
        assert max(sizes) <= MAX_CHUNK and min(sizes[:-1] or [MIN_CHUNK]) >= MIN_CHUNK
        if n >= 100:  # the last tasks are small, so no worker renders a long one alone
            assert sizes[-1] <= MIN_CHUNK and len(parts) >= 4 * workers


def test_unpacked_makes_the_lit_view_float_as_the_shader_wrote_it():
    import numpy as np

    from app.batch.render import UnitResult, unpacked

    lit = np.arange(256, dtype=np.uint8).reshape(16, 16, 1).repeat(3, axis=2)
    raw = np.linspace(0, 1, 64, dtype=np.float32).reshape(8, 8)
    res = unpacked(UnitResult("u", "k", {"lit": lit, "raw": raw}))
    assert res.images["lit"].dtype == np.float32
    assert np.array_equal(res.images["lit"], lit.astype(np.float32) / 255.0)
    assert res.images["lit"].min() == 0.0 and res.images["lit"].max() == 1.0
    assert res.images["raw"] is raw  # float views travel as they are
