"""Fault injection: every command fails early, clearly and without hanging, and never damages
an output. One test (or a few) per row of the fault table:

 1 gui --screenshot to an unwritable path          9 glTF structure errors, NaN, scale 0
 2 a corrupted reference cache                    10 gui --screenshot with a broken scene/preset
 3 --out read-only / under a file / full disk     11 preset backups and read-only presets
 4 Ctrl-C at any moment                           12 SIGTERM/SIGKILL during a write
 5 results folders of an earlier run              13 warnings without our source lines
 6 `aostudio` with no arguments                   14 preset diff of a 50 MB comment
 7 tune --out checked before the search           15 small ones (JSON message, --falloff)
 8 scenes from 1e-6 m to 1e7 m across

Then issue 21's rows ("nothing half-written"), each under a heading naming its row: 1 results
folders replaced whole (signals at five moments, full disk, file size limit, SIGKILL and the
next run; tune's three files together), 2 presets/scenes regular and capped, 3 cache entries
checked by content, 4/5/13 --set's reason, value and spelling, 6 lengths past float32 or the
scene's scale, 7 selftest --out, 8 read-only and pseudo file systems, 9 a closed or full
stdout, 10 nothing left in a new folder, 11 the lock, 12 links at out/sheet.png, 14 the rays
bound and the time-left line.

Renders are tiny (64x36 and less) with few rays. Subprocesses where a signal, a GUI or
another user is involved; the CLI in-process (app.cli.main) everywhere else.

"Read-only folder" as root: the command runs as user 65534 (root ignores permission bits); a
path under a regular file is the other variant. "Full disk": a 64 KiB tmpfs, which needs root
(skipped with the reason otherwise; in CI as root the mount must work).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from app import DEFAULT_SCENE, ROOT, cli, fileio
from app import presets as P
from app.interrupts import deferred, handlers, shielded

SMALL = ["--size", "64x36"]
TINY = ["--size", "32x18"]


# --- helpers ------------------------------------------------------------------------------------


def run(argv, capsys):
    """The CLI in-process: (exit status, stdout, stderr)."""
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # every run shows its warnings, as a fresh process does
        code = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def env(tmp_path: Path | None = None) -> dict:
    e = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    e["PYTHONPATH"] = str(ROOT)
    if tmp_path is not None:
        e["AOSTUDIO_CACHE"] = str(tmp_path / "cache")
    return e


def command(argv) -> list[str]:
    return [sys.executable, "-m", "app.cli", *[str(a) for a in argv]]


def sub(argv, tmp_path=None, timeout=60, nobody=False) -> subprocess.CompletedProcess:
    """The CLI in a subprocess (a fresh interpreter, as a user runs it); ``nobody``: as a user
    that permission bits apply to (:func:`unprivileged`)."""
    cmd, fn = unprivileged(command(argv)) if nobody else (command(argv), None)
    return subprocess.run(
        cmd,
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env(tmp_path),
        timeout=timeout,
        preexec_fn=fn,
    )


_NOBODY: list | None = None


def unprivileged(cmd: list[str]) -> tuple[list[str], object]:
    """(command, preexec_fn) that runs ``cmd`` respecting permission bits: as root, as user
    65534 (by setpriv when there is one, else setuid in the child). Skips the test, saying
    why, when user 65534 cannot start the interpreter at all."""
    global _NOBODY
    if os.geteuid() != 0:
        return cmd, None

    def drop():
        os.setgroups([])
        os.setgid(65534)
        os.setuid(65534)

    if _NOBODY is None:
        setpriv = shutil.which("setpriv")
        ways = [(["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"], None)]
        ways = (ways if setpriv else []) + [([], drop)]
        _NOBODY = []
        for prefix, fn in ways:
            try:
                ok = (
                    subprocess.run(
                        [*prefix, sys.executable, "-c", "import app"],
                        cwd=ROOT,
                        env=env(),
                        preexec_fn=fn,
                        capture_output=True,
                        timeout=60,
                    ).returncode
                    == 0
                )
            except OSError:
                ok = False
            if ok:
                _NOBODY = [prefix, fn]
                break
    if not _NOBODY:
        pytest.skip(
            "read-only-folder variant: as root permission bits do not apply, and user 65534 "
            f"cannot start {sys.executable} (neither by setpriv nor by setuid)"
        )
    prefix, fn = _NOBODY
    return [*prefix, *cmd], fn


def one_error_line(err: str, *needles: str) -> str:
    """stderr is exactly one ``aostudio: error:`` line holding every needle (after any
    ``notice:`` lines about the parameters); no traceback."""
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("notice: ")]
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    assert lines[0].startswith("aostudio: error: "), err
    for n in needles:
        assert str(n) in lines[0], (n, err)
    return lines[0]


def without_estimates(err: str) -> str:
    """stderr less the one line a long trace prints with its time left (app/analysis/
    reference.py trace_to)."""
    return "".join(
        ln for ln in err.splitlines(keepends=True) if not ln.rstrip().endswith("Ctrl-C stops it)")
    )


def sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in Path(folder).iterdir() if p.name.endswith(".tmp"))


@pytest.fixture
def shared_tmp():
    """A folder user 65534 can enter (pytest's tmp_path is private to root)."""
    d = Path(tempfile.mkdtemp(prefix="aostudio-faults-", dir="/tmp"))
    d.chmod(0o755)
    yield d
    for p in d.rglob("*"):
        if p.is_dir():
            p.chmod(0o755)
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture
def read_only(shared_tmp):
    d = shared_tmp / "ro"
    d.mkdir()
    (d / "old.png").write_bytes(b"earlier")
    d.chmod(0o555)
    return d


@pytest.fixture
def under_a_file(tmp_path):
    f = tmp_path / "plain.txt"
    f.write_text("a regular file\n")
    return f


def tmpfs(folder: Path, options: str, variant: str):
    """A tmpfs mounted at ``folder`` with ``options`` for the fixture's duration (a
    generator for ``yield from``); skipped, saying why, where it cannot be mounted (CI as
    root must mount it)."""
    folder.mkdir()
    if os.geteuid() != 0:
        pytest.skip(f"{variant} variant: mounting a tmpfs needs root")
    res = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)],
        capture_output=True,
        text=True,
    )
    if res.returncode != 0:
        if os.environ.get("CI"):
            pytest.fail(f"CI runs as root and must mount a tmpfs: {res.stderr.strip()}")
        pytest.skip(f"{variant} variant: cannot mount a tmpfs here ({res.stderr.strip()})")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)


@pytest.fixture
def full_disk(tmp_path):
    """A 128 KiB tmpfs (filled by :func:`fill` to give ENOSPC), unmounted after."""
    yield from tmpfs(tmp_path / "disk", "size=128k", "ENOSPC")


def fill(disk: Path, leave: int = 0) -> None:
    """Fill ``disk`` so that only ``leave`` bytes stay free."""
    free = shutil.disk_usage(disk).free
    with open(disk / "ballast", "ab") as f:
        try:
            f.write(b"\0" * max(0, free - leave))
        except OSError:
            pass


# --- glTF files with known faults ---------------------------------------------------------------

QUAD = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
QUAD_IDX = np.array([0, 1, 2, 0, 2, 3], np.uint32)


def gltf_file(
    folder: Path,
    positions=QUAD,
    indices=QUAD_IDX,
    *,
    name="t.gltf",
    uri="t.bin",
    cut_bin=0,
    view_extra=0,
    node=None,
) -> Path:
    """A one-quad glTF with an external .bin; ``cut_bin`` bytes are cut off the .bin,
    ``view_extra`` makes the POSITION view claim more than its buffer has, ``node`` replaces
    the mesh node's transform fields."""
    pos = np.ascontiguousarray(positions, np.float32)
    idx = np.ascontiguousarray(indices, np.uint32)
    blob = pos.tobytes() + idx.tobytes()
    g = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "quad", **(node or {})}],
        "meshes": [{"name": "quad", "primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(blob), "uri": uri}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": pos.nbytes + view_extra},
            {"buffer": 0, "byteOffset": pos.nbytes, "byteLength": idx.nbytes},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(pos), "type": "VEC3"},
            {"bufferView": 1, "componentType": 5125, "count": len(idx), "type": "SCALAR"},
        ],
    }
    if uri == "t.bin":
        (folder / "t.bin").write_bytes(blob[: len(blob) - cut_bin])
    path = folder / name
    path.write_text(json.dumps(g))
    return path


def scaled_gear_stage(factor: float, out: Path) -> Path:
    """The default scene under a root node scaled by ``factor`` (its camera's clip planes
    scaled with it), written as a .glb."""
    data = DEFAULT_SCENE.read_bytes()
    n = struct.unpack_from("<I", data, 12)[0]
    g = json.loads(data[20 : 20 + n])
    g["nodes"].append({"name": "scale", "scale": [factor] * 3, "children": g["scenes"][0]["nodes"]})
    g["scenes"][0]["nodes"] = [len(g["nodes"]) - 1]
    for cam in g.get("cameras", []):
        cam["perspective"]["znear"] *= factor
        cam["perspective"]["zfar"] *= factor
    text = json.dumps(g).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<2I", len(text), 0x4E4F534A) + text + data[20 + n :]
    out.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
    return out


# --- 1: gui --screenshot to an unwritable path ----------------------------------------------------


@pytest.mark.parametrize("where", ["read_only", "under_a_file"])
def test_gui_screenshot_to_an_unwritable_path_exits_at_once(where, request):
    folder = request.getfixturevalue(where)
    shot = folder / "shot.png"
    t0 = time.monotonic()
    res = sub(["gui", *TINY, "--screenshot", shot], timeout=30, nobody=where == "read_only")
    assert time.monotonic() - t0 < 15
    assert res.returncode == 2
    one_error_line(res.stderr, f"--screenshot {shot}")
    assert not shot.exists()


def test_gui_screenshot_write_failure_is_reported_once_not_every_frame(tmp_path, under_a_file):
    """The window's own write (past the early check, which is switched off here) fails once,
    says so and exits 2 instead of retrying every frame at 100 % CPU."""
    shot = under_a_file / "shot.png"
    script = (
        "import sys; from app import fileio, cli\n"
        "fileio.check_output = lambda path, *a, **k: path\n"
        "sys.exit(cli.main(sys.argv[1:]))\n"
    )
    argv = ["gui", *TINY, "--window", "160x100", "--screenshot", str(shot)]
    t0 = time.monotonic()
    res = subprocess.run(
        [sys.executable, "-c", script, *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env(tmp_path),
        timeout=60,
    )
    assert time.monotonic() - t0 < 45
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if "shot.png" in ln]
    assert len(lines) == 1 and lines[0].startswith("aostudio gui: --screenshot: "), res.stderr
    assert "a file is in the way" in lines[0]


# --- 2: a corrupted reference cache heals itself --------------------------------------------------


REFERENCE = ["render", "--algo", "reference", "--rays", "2", *TINY]


@pytest.fixture(scope="module")
def cached_reference(gl, tmp_path_factory):
    """A good cache entry and the truth it holds, made once for the variants below."""
    folder = tmp_path_factory.mktemp("reference")
    saved = os.environ.get("AOSTUDIO_CACHE")
    os.environ["AOSTUDIO_CACHE"] = str(folder / "cache")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            assert cli.main([*REFERENCE, "--out", str(folder / "a.npy")]) == 0
    finally:
        if saved is None:
            os.environ.pop("AOSTUDIO_CACHE")
        else:
            os.environ["AOSTUDIO_CACHE"] = saved
    (entry,) = (folder / "cache" / "reference").glob("*.npz")
    return entry.name, entry.read_bytes(), np.load(folder / "a.npy")


@pytest.mark.parametrize(
    "damage",
    [
        "truncated",
        "empty",
        "wrong version",
        "missing array",
        # issue 21, row 3: entries that load but hold the wrong content
        "wrong length",
        "NaN sums",
        "float32 sums",
        "sums past N",
        "another key",
    ],
)
def test_corrupted_reference_cache_is_reported_and_recomputed(
    cached_reference, tmp_path, capsys, monkeypatch, damage
):
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))
    argv = [*REFERENCE, "--out", tmp_path / "a.npy"]
    name, good, first = cached_reference
    entry = tmp_path / "cache" / "reference" / name
    entry.parent.mkdir(parents=True)
    entry.write_bytes(good)
    if damage == "truncated":
        entry.write_bytes(good[: len(good) // 2])
    elif damage == "empty":
        entry.write_bytes(b"")
    else:
        with np.load(entry) as z:
            arrays = dict(z)
        first_sum = next(k for k in arrays if k.startswith("sum_"))
        if damage == "wrong version":
            arrays["format"] = np.array(999)
        elif damage == "missing array":
            arrays.pop(first_sum)
        elif damage == "wrong length":
            arrays[first_sum] = arrays[first_sum][:10]
        elif damage == "NaN sums":
            arrays[first_sum][3] = np.nan
        elif damage == "float32 sums":
            arrays[first_sum] = arrays[first_sum].astype(np.float32)
        elif damage == "sums past N":
            arrays[first_sum][0] = float(arrays["rays_done"]) + 1
        else:  # a good entry of another frame, copied under this one's name
            arrays["key"] = np.array("0" * 40)
        with open(entry, "wb") as f:
            np.savez(f, **arrays)
    code, _, err = run(argv, capsys)
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("aostudio: warning: ") and "unreadable reference cache" in lines[0]
    assert "recomputing" in lines[0]
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), first)  # the same truth again
    code, _, err = run(argv, capsys)  # healed: read back without a word
    assert code == 0 and err == ""
    assert temporaries(entry.parent) == []


# --- 3: --out read-only, under a regular file, on a full disk -----------------------------------

OUT_COMMANDS = {
    "render": lambda out: ["render", *TINY, "--out", out / "x.png"],
    "compare": lambda out: ["compare", *TINY, "--rays", "1", "--out", out / "cmp"],
    "sweep": lambda out: ["sweep", *TINY, "--grid", "s=6", "--rays", "1", "--out", out / "sw"],
    "stability": lambda out: ["stability", *TINY, "--large", "none", "--out", out / "st"],
}


@pytest.mark.parametrize("name", sorted(OUT_COMMANDS))
def test_out_under_a_regular_file_is_refused_before_any_work(name, under_a_file, capsys):
    argv = OUT_COMMANDS[name](under_a_file)
    code, stdout, err = run(argv, capsys)
    assert code == 2
    one_error_line(err, f"--out {argv[-1]}", f"{under_a_file} is a file, not a folder")
    assert "r = " not in stdout  # refused before the scene was even loaded


@pytest.mark.parametrize("name", sorted(OUT_COMMANDS))
def test_out_in_a_read_only_folder_is_refused_before_any_work(name, read_only):
    argv = OUT_COMMANDS[name](read_only)
    res = sub(argv, nobody=True)
    assert res.returncode == 2, res.stderr
    one_error_line(res.stderr, f"--out {argv[-1]}", "permission denied")
    assert "r = " not in res.stdout
    assert sorted(p.name for p in read_only.iterdir()) == ["old.png"]


@pytest.mark.parametrize("name", sorted(OUT_COMMANDS))
def test_out_on_a_full_disk_is_refused_before_any_work(name, full_disk, capsys):
    fill(full_disk)
    argv = OUT_COMMANDS[name](full_disk)
    code, stdout, err = run(argv, capsys)
    assert code == 2
    line = one_error_line(err, f"--out {argv[-1]}")
    assert "no space left" in line or "not enough room" in line
    assert "r = " not in stdout


def test_a_full_disk_while_writing_is_one_line_and_the_old_file_stays(gl, full_disk, capsys):
    out = full_disk / "a.png"
    code, _, err = run(["render", *SMALL, "--out", out], capsys)
    assert code == 0, err
    before = sha(out)
    fill(full_disk, leave=8192)  # room for the early check (64·36 bytes), not for the PNG
    code, _, err = run(["render", *SMALL, "--set", "r=0.3", "--out", out], capsys)
    assert code == 2
    one_error_line(err, f"{out}: could not write it (no space left", "previous file is unchanged")
    assert sha(out) == before and temporaries(full_disk) == []


def test_a_permission_error_while_writing_is_one_line_and_the_old_file_stays(tmp_path):
    out = tmp_path / "a.png"
    out.write_bytes(b"earlier")

    def write(tmp):
        Path(tmp).write_bytes(b"half")
        raise PermissionError(13, "Permission denied", tmp)

    with pytest.raises(fileio.OutputError) as info:
        fileio.atomic_write(out, write)
    assert str(info.value) == (
        f"{out}: could not write it (permission denied); the previous file is unchanged"
    )
    assert out.read_bytes() == b"earlier" and temporaries(tmp_path) == []


# --- 4: Ctrl-C at any moment --------------------------------------------------------------------


def test_ctrl_c_at_any_moment_is_rc_130_one_line_and_untouched_outputs(gl, tmp_path):
    """SIGINT into a render (a long ray-traced truth), at moments from the imports (trimesh's
    import swallowed it: rc 0 and the file replaced) to the middle of the tracing."""
    out = tmp_path / "a.npy"
    out.write_bytes(b"the earlier output")
    before = sha(out)
    argv = ["render", "--algo", "reference", "--rays", "100000", *SMALL, "--out", out]
    for delay in (0.3, 0.9, 1.8, 3.5):
        proc = subprocess.Popen(
            command(argv),
            cwd=ROOT,
            env=env(tmp_path),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 130, (delay, err)
        assert without_estimates(err) == "aostudio: interrupted\n", (delay, err)
        assert sha(out) == before and temporaries(tmp_path) == []


def test_an_interrupt_in_an_import_is_held_until_it_returns():
    """Inside the CLI's handlers, SIGINT during an import (or a deferred block) that swallows
    BaseException, as trimesh's imports do, still ends in KeyboardInterrupt afterwards."""
    before = signal.getsignal(signal.SIGINT)
    with handlers():
        with pytest.raises(KeyboardInterrupt):
            with deferred():
                try:
                    os.kill(os.getpid(), signal.SIGINT)
                    time.sleep(0.05)
                except BaseException:  # what trimesh does around its optional imports
                    pytest.fail("the interrupt was raised inside the import")
        reached = False
        with pytest.raises(KeyboardInterrupt):
            with shielded():
                try:
                    os.kill(os.getpid(), signal.SIGINT)
                    time.sleep(0.5)
                except BaseException:
                    reached = True  # swallowed, as trimesh's loaders do
        assert reached
    assert signal.getsignal(signal.SIGINT) is before


# --- 5: results folders of an earlier run -------------------------------------------------------


@pytest.mark.parametrize("name", ["compare", "sweep", "stability"])
def test_a_folder_of_earlier_results_is_refused_without_force(name, tmp_path, capsys):
    folder = tmp_path / "results"
    folder.mkdir()
    earlier = {"compare": "metrics.json", "sweep": "points.csv", "stability": "report.md"}[name]
    (folder / earlier).write_text("an earlier run\n")
    argv = OUT_COMMANDS[name](tmp_path)
    argv[-1] = folder
    code, stdout, err = run(argv, capsys)
    assert code == 2
    one_error_line(err, f"--out {folder}", earlier, "--force")
    assert (folder / earlier).read_text() == "an earlier run\n" and "r = " not in stdout


def test_stability_force_replaces_the_report_and_leaves_no_stale_thumbnails(
    gl, tmp_path, capsys, monkeypatch
):
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "st"
    base = ["stability", *TINY, "--large", "none", "--algos", "alchemy", "--out", folder]
    code, _, err = run([*base, "--only", "plane d16"], capsys)
    assert code in (0, 1), err
    thumbs = sorted(p.name for p in (folder / "thumbs").iterdir())
    assert len(thumbs) > 1
    (folder / "notes.txt").write_text("mine\n")
    code, _, err = run([*base, "--only", "plane d16, β = 0"], capsys)
    assert code == 2 and "--force" in err
    code, _, err = run([*base, "--only", "plane d16, β = 0", "--force"], capsys)
    assert code in (0, 1), err
    assert sorted(p.name for p in (folder / "thumbs").iterdir()) == ["000_alchemy.png"]
    assert (folder / "notes.txt").read_text() == "mine\n"  # not ours: never removed
    report = (folder / "report.md").read_text()
    assert "thumbs/001" not in report


def test_compare_force_replaces_its_files_and_removes_the_stale_ones(
    gl, tmp_path, capsys, monkeypatch
):
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "cmp"
    folder.mkdir()
    earlier = ["sheet.png", "metrics.json", "error_retired.png"]  # the last one not rewritten
    for name in earlier:
        (folder / name).write_bytes(b"an earlier run's file")
    manifest = {"tool": fileio.TOOL, "command": "compare", "files": earlier}
    (folder / fileio.MANIFEST).write_text(json.dumps(manifest))
    (folder / "error_mine.png").write_bytes(b"a file the tool did not list")
    argv = ["compare", *TINY, "--rays", "4", "--calibration-rays", "2", "--repeat", "1"]
    code, _, err = run([*argv, "--out", folder, "--force"], capsys)
    assert code == 0, err
    assert not (folder / "error_retired.png").exists()
    assert (folder / "error_mine.png").read_bytes() == b"a file the tool did not list"
    assert (folder / "metrics.json").read_bytes() != b"an earlier run's file"
    manifest = json.loads((folder / fileio.MANIFEST).read_text())
    assert "metrics.json" in manifest["files"] and "error_retired.png" not in manifest["files"]
    assert "error_mine.png" not in manifest["files"]


# --- 6: `aostudio` with no arguments ------------------------------------------------------------


def test_no_arguments_never_overwrites_a_file_it_did_not_write(gl, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for var in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(var, raising=False)
    (tmp_path / "out").mkdir()
    theirs = tmp_path / "out" / "sheet.png"
    theirs.write_bytes(b"someone's picture")
    code, stdout, err = run([], capsys)
    assert code == 0, err
    ours = tmp_path / "out" / "sheet-2.png"
    assert theirs.read_bytes() == b"someone's picture"
    assert "was not written by aostudio" in stdout and str(ours) in stdout
    from app.views import written_by_us

    assert written_by_us(ours) and not written_by_us(theirs)
    assert cli.default_out(cli.DEFAULT_OUT.resolve(), say=lambda _t: None) == ours  # ours: reused


# --- 7: tune --out checked before the search ----------------------------------------------------


def test_tune_out_at_another_tools_file_or_a_folder_is_refused_before_the_search(tmp_path, capsys):
    foreign = tmp_path / "theirs.json"
    foreign.write_text('{"written": "by another tool"}\n')
    for out, needle in ((foreign, "not written by Alchemy AO Studio"), (tmp_path, "is a folder")):
        code, _, err = run(["tune", *TINY, "--budget-ms", "5", "--out", out], capsys)
        assert code == 2
        one_error_line(err, f"--out {out}", needle)
        assert "search" not in err
    assert foreign.read_text() == '{"written": "by another tool"}\n'


def test_tune_out_in_a_read_only_folder_is_refused_before_the_search(read_only):
    out = read_only / "tuned.json"
    res = sub(["tune", *TINY, "--budget-ms", "5", "--out", out], nobody=True)
    assert res.returncode == 2
    one_error_line(res.stderr, f"--out {out}", "permission denied")


# --- 8: scenes from 1e-6 m to 1e7 m across ------------------------------------------------------


def test_a_1e7_m_and_a_1e_6_m_scene_render_with_the_defaults(gl, tmp_path, capsys):
    ao = {}
    for size_m in (17.37, 1e7, 1e-6):  # the gear stage's diagonal, then scaled to these
        scene = scaled_gear_stage(size_m / 17.37, tmp_path / f"s{size_m:g}.glb")
        out = tmp_path / f"s{size_m:g}.npy"
        code, stdout, err = run(["render", scene, *SMALL, "--view", "raw", "--out", out], capsys)
        assert code == 0, err
        assert "(3 % of the" in stdout and "Warning" not in err
        ao[size_m] = np.load(out)
        assert np.isfinite(ao[size_m]).all()
    for size_m in (1e7, 1e-6):  # the estimator is scale-free with the scene's defaults
        assert np.abs(ao[size_m] - ao[17.37]).mean() < 1e-3


def test_a_scene_too_large_for_r_names_it_its_size_and_the_set_r_to_use(tmp_path, capsys):
    scene = scaled_gear_stage(1e10, tmp_path / "galaxy.glb")
    code, _, err = run(["render", scene, *TINY, "--out", tmp_path / "a.png"], capsys)
    assert code == 2
    one_error_line(err, "galaxy:", "m across", "--set r=")


def test_an_overflowing_node_matrix_is_one_line_without_numpy_warnings(tmp_path, capsys):
    big = [1e308, 0, 0, 0, 0, 1e308, 0, 0, 0, 0, 1e308, 0, 0, 0, 0, 1]
    scene = gltf_file(tmp_path, node={"matrix": big})
    code, _, err = run(["render", scene, *TINY, "--out", tmp_path / "a.png"], capsys)
    assert code == 2
    one_error_line(err, str(scene), "node 'quad'", "float range")
    assert "RuntimeWarning" not in err


# --- 9: glTF structure errors, NaN geometry, scale 0 --------------------------------------------


@pytest.mark.parametrize(
    "fault,needles",
    [
        ({"cut_bin": 10}, ["buffer 0 ('t.bin') has 62 bytes, fewer than its byteLength 72"]),
        ({"view_extra": 100}, ["bufferView 0 (bytes 0..148) runs past the end of buffer 0"]),
        ({"uri": "/etc/passwd"}, ["buffer 0 uri '/etc/passwd' points outside the scene's folder"]),
        ({"uri": "../t.bin"}, ["buffer 0 uri '../t.bin' points outside the scene's folder"]),
        ({"positions": np.full((4, 3), np.nan)}, ["no finite geometry", "'quad'", "NaN"]),
        ({"node": {"scale": [0, 0, 0]}}, ["the scene has no size"]),
        ({"node": {"translation": [float("nan"), 0, 0]}}, ["node 'quad'", "non-finite transform"]),
    ],
    ids=[
        "truncated bin",
        "view past buffer",
        "absolute uri",
        "parent uri",
        "all NaN",
        "scale 0",
        "NaN transform",
    ],
)
def test_broken_gltf_is_one_line_naming_what_is_wrong(tmp_path, capsys, fault, needles):
    folder = tmp_path / "scene"
    folder.mkdir()
    if fault.get("uri") == "../t.bin":
        (tmp_path / "t.bin").write_bytes(b"\0" * 72)
    scene = gltf_file(folder, **fault)
    code, _, err = run(["render", scene, *TINY, "--out", tmp_path / "a.png"], capsys)
    assert code == 2
    line = one_error_line(err, f"{scene}: ", *needles)
    for wrong in ("AssertionError", "FilePathResolver", "only Trimesh", "% of the"):
        assert wrong not in line
    assert not (tmp_path / "a.png").exists()


def _material(g: dict, material: dict) -> None:
    g["materials"] = [material]
    g["meshes"][0]["primitives"][0]["material"] = 0


@pytest.mark.parametrize(
    "edit,needles",
    [
        (lambda g: g["nodes"][0].update(matrix=[1, 0, 0]), ["nodes[0].matrix has 3 elements"]),
        (lambda g: g["nodes"][0].update(translation=[1, 2]), ["nodes[0].translation has 2"]),
        (lambda g: g["nodes"][0].update(rotation=[0, 0, 1]), ["nodes[0].rotation has 3", "4"]),
        (lambda g: g["nodes"][0].update(scale="big"), ["nodes[0].scale is 'big'", "3 numbers"]),
        (lambda g: g["nodes"][0].update(weights=["a"]), ["nodes[0].weights is ['a']", "numbers"]),
        (lambda g: g["meshes"][0].update(weights=[None]), ["meshes[0].weights is [None]"]),
        (
            lambda g: g["bufferViews"][1].update(byteOffset=-12),
            ["bufferViews[1].byteOffset is negative (-12)"],
        ),
        (
            lambda g: g["accessors"][1].update(byteOffset=-12),
            ["accessors[1].byteOffset is negative (-12)"],
        ),
        (lambda g: g["accessors"][0].update(count="4"), ["accessors[0].count is '4'", "integer"]),
        (
            lambda g: g["accessors"][1].pop("componentType"),
            ["accessors[1].componentType is missing"],
        ),
        (
            lambda g: g["bufferViews"][0].update(byteStride=1.5),
            ["bufferViews[0].byteStride is 1.5"],
        ),
        (lambda g: g["buffers"][0].update(uri=7), ["buffers[0].uri is 7", "string"]),
        (
            lambda g: g["accessors"][0].update(sparse={"count": 1}),
            ["accessors[0].sparse.indices is missing"],
        ),
        (lambda g: g["meshes"][0]["primitives"][0].update(mode="4"), ["primitives[0].mode is '4'"]),
        (
            lambda g: g["accessors"][0].update(
                sparse={
                    "count": 1,
                    "indices": {"bufferView": 1, "componentType": 5126},
                    "values": {"bufferView": 0},
                }
            ),
            ["accessors[0].sparse.indices.componentType is 5126", "5125"],
        ),
        (
            lambda g: _material(
                g, {"alphaMode": "MASK", "pbrMetallicRoughness": {"baseColorFactor": [1, 1]}}
            ),
            ["materials[0].pbrMetallicRoughness.baseColorFactor has 2 elements"],
        ),
        (
            lambda g: _material(g, {"alphaMode": "MASK", "alphaCutoff": "half"}),
            ["materials[0].alphaCutoff is 'half'", "a number"],
        ),
    ],
    ids=[
        "matrix",
        "translation",
        "rotation",
        "scale",
        "node weights",
        "mesh weights",
        "view offset",
        "accessor offset",
        "count",
        "componentType",
        "stride",
        "uri",
        "sparse",
        "mode",
        "sparse index type",
        "baseColorFactor",
        "alphaCutoff",
    ],
)
def test_a_wrong_json_type_or_length_names_the_field(tmp_path, capsys, edit, needles):
    scene = _edited(gltf_file(tmp_path), edit)
    code, _, err = run(["render", scene, *TINY, "--out", tmp_path / "a.png"], capsys)
    assert code == 2
    line = one_error_line(err, f"{scene}: ", *needles)
    for generic in ("malformed glTF", "Error", "runs past"):
        assert generic not in line


def test_indices_past_the_vertices_on_every_triangle_name_the_accessor(tmp_path, capsys):
    scene = gltf_file(tmp_path, indices=np.array([0, 1, 9, 0, 7, 2]))
    code, _, err = run(["render", scene, *TINY, "--out", tmp_path / "a.png"], capsys)
    assert code == 2
    line = one_error_line(
        err, f"{scene}: ", "index past its vertices", "accessor 1", "index 9", "has 4 vertices"
    )
    assert "empty" not in line


def test_indices_past_the_vertices_on_some_triangles_are_a_warning(gl, tmp_path, capsys):
    scene = gltf_file(tmp_path, indices=np.array([0, 1, 2, 0, 9, 3]))
    code, _, err = run(["render", scene, *TINY, "--out", tmp_path / "a.png"], capsys)
    assert code == 0, err
    assert "dropped 1 triangles with out-of-range indices" in err


# --- 10: gui --screenshot with a scene or preset that fails to load -------------------------------


def test_gui_screenshot_with_a_broken_scene_or_preset_fails_instead_of_falling_back(
    tmp_path, capsys
):
    garbage = tmp_path / "random.glb"
    garbage.write_bytes(os.urandom(256))
    trunc = tmp_path / "trunc.json"
    trunc.write_bytes((ROOT / "presets" / "default.json").read_bytes()[:60])
    shot = tmp_path / "shot.png"
    for argv, needle in (
        (["gui", garbage], f"{garbage}: not a binary glTF"),
        (["gui", "--preset", trunc], f"{trunc}: not valid JSON"),
    ):
        code, _, err = run([*argv, *TINY, "--screenshot", shot], capsys)
        assert code == 2
        one_error_line(err, needle)
        assert not shot.exists()


# --- 11: preset backups and read-only presets ---------------------------------------------------


def test_preset_export_keeps_numbered_backups_and_never_overwrites_a_foreign_bak(tmp_path, capsys):
    out = tmp_path / "x.json"
    theirs = tmp_path / "x.json.bak"
    theirs.write_text("someone's backup\n")
    for k in (1, 2, 3):
        code, _, err = run(["preset", "export", "--set", f"k={k}", "--out", out], capsys)
        assert code == 0, err
    assert theirs.read_text() == "someone's backup\n"
    assert [p.name for p in P.backups(out)] == ["x.json.1.bak", "x.json.2.bak"]
    assert P.load(P.backups(out)[-1]).values["k"] == 2.0 and P.load(out).values["k"] == 3.0


def test_preset_export_respects_a_read_only_file_unless_forced(tmp_path, capsys):
    out = tmp_path / "x.json"
    assert run(["preset", "export", "--out", out], capsys)[0] == 0
    out.chmod(0o444)
    before = sha(out)
    code, _, err = run(["preset", "export", "--set", "k=2", "--out", out], capsys)
    assert code == 2
    one_error_line(err, str(out), "read-only", "--force")
    assert sha(out) == before
    assert run(["preset", "export", "--set", "k=2", "--out", out, "--force"], capsys)[0] == 0
    assert P.load(out).values["k"] == 2.0


# --- 12: SIGTERM and SIGKILL during a write -----------------------------------------------------

SLOW_WRITER = """
import sys, time
from app.fileio import atomic_write
from app.interrupts import Terminated, handlers

def write(tmp):
    with open(tmp, "wb") as f:
        f.write(b"x" * 1_200_000)
        f.flush()
        print("writing", flush=True)
        time.sleep(60)

with handlers():
    try:
        atomic_write(sys.argv[1], write)
    except Terminated:
        sys.exit(143)
"""


def slow_writer(target: Path, tmp_path: Path) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-c", SLOW_WRITER, str(target)],
        cwd=ROOT,
        env=env(tmp_path),
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout.readline() == "writing\n"
    assert len(temporaries(target.parent)) == 1
    return proc


def test_sigterm_during_a_write_removes_the_temporary_file(tmp_path):
    target = tmp_path / "a.png"
    target.write_bytes(b"earlier")
    proc = slow_writer(target, tmp_path)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 143
    assert temporaries(tmp_path) == [] and target.read_bytes() == b"earlier"


def test_sigterm_during_a_render_is_rc_143_one_line_and_untouched_outputs(gl, tmp_path):
    out = tmp_path / "a.npy"
    out.write_bytes(b"earlier")
    argv = ["render", "--algo", "reference", "--rays", "100000", *SMALL, "--out", out]
    proc = subprocess.Popen(
        command(argv),
        cwd=ROOT,
        env=env(tmp_path),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(2.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and without_estimates(err) == "aostudio: terminated\n"
    assert out.read_bytes() == b"earlier" and temporaries(tmp_path) == []


def test_a_killed_writers_temporary_file_is_removed_by_the_next_write(gl, tmp_path):
    target = tmp_path / "a.png"
    target.write_bytes(b"earlier")
    proc = slow_writer(target, tmp_path)
    proc.kill()
    proc.wait(timeout=30)
    (left,) = temporaries(tmp_path)  # SIGKILL: nothing could clean up
    assert left.startswith(".a.png.") and (tmp_path / left).stat().st_size == 1_200_000
    res = sub(["render", *TINY, "--out", target], tmp_path)
    assert res.returncode == 0, res.stderr
    assert temporaries(tmp_path) == [] and target.read_bytes()[:4] == b"\x89PNG"


# --- 13: warnings show the message only ---------------------------------------------------------


def test_a_scene_warning_is_one_line_without_our_source(tmp_path, capsys):
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [np.nan, 0, 0]], np.float32)
    idx = np.array([0, 1, 2, 0, 2, 3, 0, 1, 4], np.uint32)  # the last triangle has a NaN corner
    scene = gltf_file(tmp_path, pos, idx)
    code, _, err = run(
        ["render", scene, *TINY, "--view", "raw", "--out", tmp_path / "a.npy"], capsys
    )
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("aostudio: warning: ") and "dropped 1 triangles" in lines[0]
    assert ".py:" not in err and "load_scene" not in err


# --- 14: preset diff of a 50 MB comment ---------------------------------------------------------


def test_preset_diff_elides_a_50_mb_comment(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    doc = json.loads((ROOT / "presets" / "default.json").read_text())
    a.write_text(json.dumps(doc))
    doc["comment"] = "x" * 50_000_000
    b.write_text(json.dumps(doc))
    code, stdout, _ = run(["preset", "diff", a, b], capsys)
    assert code == 0
    assert len(stdout) < 2000 and max(len(line) for line in stdout.splitlines()) < 300
    assert "50,000,000 characters" in stdout


# --- 15: small ones -------------------------------------------------------------------------------


def test_json_errors_say_at_line_once(tmp_path, capsys):
    bad = tmp_path / "p.json"
    bad.write_text('{\n"name": "unterminated\n}\n')
    code, _, err = run(["preset", "validate", bad], capsys)
    assert code == 1
    assert "at at" not in err and "line 2" in err


def test_falloff_without_algo_reference_is_refused(tmp_path, capsys):
    code, _, err = run(["render", *TINY, "--falloff", "vo", "--out", tmp_path / "a.png"], capsys)
    assert code == 2
    one_error_line(err, "--falloff vo", "--algo reference")


# === issue 21: nothing half-written ==============================================================
#
# Row 1: a results folder is the old run or the new one, file for file (full disk, file size
# limit, SIGINT/SIGTERM at several moments up to the swap, SIGKILL and the next run); 10:
# nothing left behind in a new folder; 11: a lock against two runs into one folder; 12: a link
# at out/sheet.png.

# A run of the CLI that stops at a chosen moment and waits for a line on stdin, so a signal
# lands there and nowhere else: "work" (after check(), before any file), the name of a file
# about to be written (into the staging folder), the manifest (inside finish(), signals held),
# "swap" (the new run swapped in, the old one not yet removed).
PAUSED = """
import os, sys
from pathlib import Path
from app import cli, fileio

at = os.environ["AOSTUDIO_PAUSE_AT"]

def pause():
    print("at " + at, flush=True)
    sys.stdin.readline()

redirected = fileio._redirected
def before_write(path):
    if Path(path).name == at:
        pause()
    return redirected(path)
fileio._redirected = before_write

check = fileio.ResultsFolder.check
def after_check(self):
    check(self)
    if at == "work":
        pause()
fileio.ResultsFolder.check = after_check

remove = fileio.ResultsFolder._remove_tree
def after_swap(root):
    if at == "swap":
        pause()
    remove(root)
fileio.ResultsFolder._remove_tree = staticmethod(after_swap)
sys.exit(cli.main(sys.argv[1:]))
"""

COMPARE = ["compare", *TINY, "--rays", "2", "--calibration-rays", "2", "--repeat", "1"]
SWEEP = ["sweep", *TINY, "--grid", "s=6", "--rays", "2", "--rounds", "1", "--repeat", "1"]


def paused(argv, at: str, tmp_path: Path, preexec_fn=None) -> subprocess.Popen:
    """The CLI in a subprocess, stopped at ``at`` (see PAUSED)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", PAUSED, *[str(a) for a in argv]],
        cwd=ROOT,
        env={**env(tmp_path), "AOSTUDIO_PAUSE_AT": at},
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=preexec_fn,
    )
    for line in proc.stdout:
        if line.startswith("at "):
            return proc
    proc.wait(timeout=60)
    pytest.fail(f"never reached {at!r}: rc {proc.returncode}, {proc.stderr.read()}")


def go_on(proc: subprocess.Popen) -> tuple[int, str]:
    """Let a paused run continue; (exit status, stderr)."""
    try:
        proc.stdin.write("go\n")
    except OSError:  # it ended already
        pass
    _, err = proc.communicate(timeout=120)  # flushes and closes stdin
    return proc.returncode, err


def snapshot(folder: Path) -> dict[str, str]:
    """sha256 of every file under ``folder`` (hidden ones included), by relative path."""
    return {
        p.relative_to(folder).as_posix(): sha(p)
        for p in sorted(Path(folder).rglob("*"))
        if p.is_file() and not p.is_symlink()
    }


def beside(folder: Path) -> list[str]:
    """What the tool keeps beside a results folder while it runs: staging, lock, replaced."""
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}."))


def users_files(folder: Path) -> dict[str, str]:
    """A note and a folder of the user's inside a results folder (they must survive)."""
    (folder / "notes.txt").write_text("my notes\n")
    (folder / "mine").mkdir(exist_ok=True)
    (folder / "mine" / "a.txt").write_text("mine too\n")
    return {"notes.txt": sha(folder / "notes.txt"), "mine/a.txt": sha(folder / "mine" / "a.txt")}


def assert_whole_new_run(folder: Path, theirs: dict[str, str], old: dict[str, str]) -> None:
    """``folder`` holds exactly the new run its manifest lists, the user's files untouched."""
    now = snapshot(folder)
    manifest = json.loads((folder / fileio.MANIFEST).read_text())
    assert set(now) == {*manifest["files"], fileio.MANIFEST, *theirs}, now
    assert {k: now[k] for k in theirs} == theirs
    assert all(now[f] != old.get(f) for f in manifest["files"] if f.endswith(".json"))


@pytest.fixture(scope="module")
def old_compare(gl, tmp_path_factory):
    """A finished compare run (and its warm reference cache) to copy into each test."""
    base = tmp_path_factory.mktemp("old_compare")
    res = sub([*COMPARE, "--set", "r=0.3", "--out", base / "cmp"], base)
    assert res.returncode == 0, res.stderr
    return base


def copy_old_run(old: Path, tmp_path: Path, name: str = "cmp", cache: bool = True) -> Path:
    shutil.copytree(old / "cmp", tmp_path / name)
    if cache and not (tmp_path / "cache").exists():
        shutil.copytree(old / "cache", tmp_path / "cache")
    return tmp_path / name


@pytest.mark.parametrize(
    "at,sig",
    [
        ("work", signal.SIGINT),
        ("sheet.png", signal.SIGTERM),
        ("metrics.json", signal.SIGINT),  # the last file
        (fileio.MANIFEST, signal.SIGTERM),  # inside finish(): held, then the old run kept
        ("swap", signal.SIGINT),  # after the swap: the new run, whole
    ],
)
def test_a_signal_at_any_moment_of_compare_force_leaves_the_old_run_or_the_new(
    old_compare, tmp_path, at, sig
):
    folder = copy_old_run(old_compare, tmp_path)
    theirs = users_files(folder)
    before = snapshot(folder)
    proc = paused([*COMPARE, "--force", "--out", folder], at, tmp_path)
    proc.send_signal(sig)
    time.sleep(0.2)
    code, err = go_on(proc)
    assert code == (130 if sig == signal.SIGINT else 143), err
    assert err == ("aostudio: interrupted\n" if sig == signal.SIGINT else "aostudio: terminated\n")
    assert beside(folder) == []  # no staging folder, no lock, no replaced run
    if at == "swap":
        assert_whole_new_run(folder, theirs, before)
    else:
        assert snapshot(folder) == before


@pytest.mark.parametrize(
    "at,sig", [("pareto.png", signal.SIGTERM), (fileio.MANIFEST, signal.SIGINT)]
)
def test_a_signal_during_the_last_writes_of_sweep_force_keeps_the_old_run(gl, tmp_path, at, sig):
    folder = tmp_path / "sw"
    res = sub([*SWEEP, "--out", folder], tmp_path)
    assert res.returncode == 0, res.stderr
    users_files(folder)
    before = snapshot(folder)
    proc = paused([*SWEEP, "--grid", "k=2", "--force", "--out", folder], at, tmp_path)
    proc.send_signal(sig)
    time.sleep(0.2)
    code, err = go_on(proc)
    assert code == (130 if sig == signal.SIGINT else 143), err
    assert snapshot(folder) == before and beside(folder) == []


def test_compare_force_swaps_the_new_run_in_and_keeps_the_users_files(old_compare, tmp_path):
    folder = copy_old_run(old_compare, tmp_path)
    (folder / "sheet.png").unlink()
    (folder / "sheet.png").symlink_to(tmp_path / "elsewhere.png")  # row 12, in a folder
    (tmp_path / "elsewhere.png").write_bytes(b"not ours")
    theirs = users_files(folder)
    before = snapshot(folder)
    res = sub([*COMPARE, "--force", "--out", folder], tmp_path)
    assert res.returncode == 0, res.stderr
    assert_whole_new_run(folder, theirs, before)
    assert not (folder / "sheet.png").is_symlink()
    assert (tmp_path / "elsewhere.png").read_bytes() == b"not ours"
    assert beside(folder) == []


@pytest.mark.parametrize("limit", ["full disk", "ulimit -f"])
def test_compare_force_onto_a_nearly_full_disk_keeps_the_old_run(
    old_compare, tmp_path, request, limit
):
    """The new run fails on its first large file (sheet.png, ~19 KB at 32x18): one line, rc 2,
    every file as it was."""
    if limit == "full disk":
        # 128 KiB: the old run (~60 KB in 4 KiB pages, four methods) fits
        disk = request.getfixturevalue("full_disk")
        folder = copy_old_run(old_compare, disk, cache=False)
        theirs = users_files(folder)
        fill(disk, leave=12 * 1024)
        preexec = None
    else:
        folder = copy_old_run(old_compare, tmp_path)
        theirs = users_files(folder)

        def preexec():
            import resource

            resource.setrlimit(resource.RLIMIT_FSIZE, (12 * 1024, 12 * 1024))

    before = snapshot(folder)
    argv = command([*COMPARE, "--set", "r=0.3", "--force", "--out", folder])
    e = env(tmp_path)
    e["AOSTUDIO_CACHE"] = str(old_compare / "cache")  # warm: no cache write on the way
    res = subprocess.run(
        argv, capture_output=True, text=True, cwd=ROOT, env=e, timeout=120, preexec_fn=preexec
    )
    assert res.returncode == 2, res.stderr
    why = "no space left" if limit == "full disk" else "file size limit"
    one_error_line(
        res.stderr, f"--out {folder}: could not write ", why, "earlier results are unchanged"
    )
    assert snapshot(folder) == before and beside(folder) == []
    assert theirs.keys() <= before.keys()


def test_a_failed_or_interrupted_run_into_a_new_folder_leaves_nothing(old_compare, tmp_path):
    shutil.copytree(old_compare / "cache", tmp_path / "cache")
    new = tmp_path / "a" / "b" / "cmp"  # a and b do not exist either
    proc = paused([*COMPARE, "--out", new], "metrics.json", tmp_path)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.2)
    assert go_on(proc)[0] == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]

    def preexec():
        import resource

        resource.setrlimit(resource.RLIMIT_FSIZE, (12 * 1024, 12 * 1024))

    res = subprocess.run(
        command([*COMPARE, "--out", new]),
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env(tmp_path),
        timeout=120,
        preexec_fn=preexec,
    )
    assert res.returncode == 2
    one_error_line(res.stderr, f"--out {new}: could not write sheet.png", "nothing was written")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]


def test_a_second_run_into_the_same_folder_refuses_while_the_first_writes(old_compare, tmp_path):
    shutil.copytree(old_compare / "cache", tmp_path / "cache")
    folder = tmp_path / "cmp"
    first = paused([*COMPARE, "--out", folder], "work", tmp_path)
    try:
        second = sub([*COMPARE, "--out", folder], tmp_path)
        assert second.returncode == 2
        one_error_line(
            second.stderr, f"--out {folder}: another aostudio run (process {first.pid}) is writing"
        )
    finally:
        code, err = go_on(first)
    assert code == 0, err
    manifest = json.loads((folder / fileio.MANIFEST).read_text())
    assert set(snapshot(folder)) == {*manifest["files"], fileio.MANIFEST}
    assert beside(folder) == []


@pytest.mark.parametrize("at", ["metrics.json", "swap"])
def test_what_a_sigkilled_run_left_is_cleaned_by_the_next_run(old_compare, tmp_path, at):
    folder = copy_old_run(old_compare, tmp_path)
    theirs = users_files(folder)
    before = snapshot(folder)
    proc = paused([*COMPARE, "--force", "--out", folder], at, tmp_path)
    proc.kill()
    proc.wait(timeout=30)
    left = beside(folder)
    assert any(".aostudio-new." in n for n in left), left  # nothing could clean up
    if at == "swap":  # killed after the swap: the new run is there, whole
        assert_whole_new_run(folder, theirs, before)
    else:
        assert snapshot(folder) == before
    res = sub([*COMPARE, "--force", "--out", folder], tmp_path)
    assert res.returncode == 0, res.stderr
    assert "left by an aostudio run that was killed" in res.stderr
    assert beside(folder) == []
    assert_whole_new_run(folder, theirs, before)


def test_a_run_killed_mid_swap_is_put_back_by_the_next(tmp_path):
    """The states a SIGKILL can leave inside finish(): between the two renames of a swap
    without renameat2 (DIR missing), and with the user's files half moved into the new run."""
    parent = tmp_path / "p"
    parent.mkdir()
    old = parent / ".cmp.aostudio-old.999999"
    old.mkdir()
    (old / "metrics.json").write_text("old run\n")
    (old / "notes.txt").write_text("theirs\n")
    (old / fileio.MANIFEST).write_text(json.dumps({"tool": fileio.TOOL, "files": ["metrics.json"]}))
    new = parent / ".cmp.aostudio-new.999999"
    new.mkdir()
    (new / "metrics.json").write_text("new run\n")
    (new / "mine.txt").write_text("carried\n")  # carried into the new run before the kill
    (new / fileio.MANIFEST).write_text(json.dumps({"tool": fileio.TOOL, "files": ["metrics.json"]}))
    folder = fileio.ResultsFolder(parent / "cmp", "compare", ["metrics.json"], force=True)
    folder.check()
    folder.abandon()
    assert sorted(p.name for p in parent.iterdir()) == ["cmp"]
    texts = {p.name: p.read_text() for p in (parent / "cmp").iterdir()}
    assert texts.pop(fileio.MANIFEST).count("metrics.json") == 1
    assert texts == {"metrics.json": "old run\n", "notes.txt": "theirs\n", "mine.txt": "carried\n"}


def test_no_arguments_with_a_link_at_out_sheet_png_writes_beside_it(
    gl, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    for var in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(var, raising=False)
    (tmp_path / "out").mkdir()
    (tmp_path / "elsewhere").mkdir()
    assert run(["render", *TINY, "--out", tmp_path / "elsewhere" / "x.png"], capsys)[0] == 0
    before = sha(tmp_path / "elsewhere" / "x.png")  # a PNG of ours: the link looked reusable
    (tmp_path / "out" / "sheet.png").symlink_to(tmp_path / "elsewhere" / "x.png")
    code, stdout, err = run([], capsys)
    assert code == 0, err
    assert "is a symbolic link" in stdout and str(tmp_path / "out" / "sheet-2.png") in stdout
    assert sha(tmp_path / "elsewhere" / "x.png") == before
    assert sorted(p.name for p in (tmp_path / "elsewhere").iterdir()) == ["x.png"]
    assert (tmp_path / "out" / "sheet-2.png").read_bytes()[:4] == b"\x89PNG"


TUNE = ["tune", *TINY, "--views", "1", "--rays", "2", "--rounds", "1", "--repeat", "1"]
TUNE += ["--max-evals", "2"]


def fsize_limit(n: int):
    def preexec():
        import resource

        resource.setrlimit(resource.RLIMIT_FSIZE, (n, n))

    return preexec


@pytest.mark.parametrize("fault", ["SIGTERM before the report", "ulimit -f on the report"])
def test_tunes_three_files_are_replaced_together_or_not_at_all(gl, tmp_path, fault):
    out = tmp_path / "t" / "tuned.json"
    res = sub([*TUNE, "--budget-ms", "5", "--out", out], tmp_path)  # also warms the cache
    assert res.returncode in (0, 1), res.stderr
    assert sorted(p.name for p in out.parent.iterdir()) == [
        "tuned.json",
        "tuned.report.json",
        "tuned.shipped-tone.json",
    ]
    before = snapshot(out.parent)
    argv = [*TUNE, "--budget-ms", "0.001", "--out", out]  # another answer, other files
    if fault.startswith("SIGTERM"):
        proc = paused(argv, "tuned.report.json", tmp_path)
        proc.send_signal(signal.SIGTERM)
        time.sleep(0.2)
        code, err = go_on(proc)
        assert code == 143 and err.endswith("aostudio: terminated\n"), err
    else:  # the presets (~2 KB) fit under the limit, the report (~4 KB) does not
        res = subprocess.run(
            command(argv),
            capture_output=True,
            text=True,
            cwd=ROOT,
            env=env(tmp_path),
            timeout=120,
            preexec_fn=fsize_limit(3000),
        )
        assert res.returncode == 2, res.stderr
        last = res.stderr.strip().splitlines()[-1]  # after the search's progress lines
        assert "Traceback" not in res.stderr and last.startswith("aostudio: error: "), last
        assert "tuned.report.json" in last and "file size limit" in last, last
    assert snapshot(out.parent) == before  # no file replaced, no backup, no temporary


# --- issue 21, row 2: presets and scenes are regular files of a stated size ---------------------


@pytest.fixture
def odd_inputs(tmp_path):
    """A FIFO, a sparse file past each cap and /dev/zero, by kind of input."""
    fifo_json, fifo_glb = tmp_path / "fifo.json", tmp_path / "fifo.glb"
    os.mkfifo(fifo_json)
    os.mkfifo(fifo_glb)
    big_json, big_glb = tmp_path / "big.json", tmp_path / "big.glb"
    with open(big_json, "wb") as f:
        f.truncate(P.MAX_PRESET_BYTES + 1)
    from app.scene import MAX_SCENE_BYTES

    with open(big_glb, "wb") as f:
        f.truncate(MAX_SCENE_BYTES + 1)
    return {
        "preset": [
            ("/dev/zero", "is a device, not a regular file"),
            (fifo_json, "is a FIFO, not a regular file"),
            (big_json, f"is larger than a preset may be ({P.MAX_PRESET_BYTES:,} bytes)"),
        ],
        "scene": [
            ("/dev/zero", "not a regular file"),
            (fifo_glb, "not a regular file"),
            (big_glb, f"is larger than a scene may be ({MAX_SCENE_BYTES:,} bytes)"),
        ],
    }


def test_a_preset_that_is_a_device_fifo_or_too_large_is_one_line_at_once(odd_inputs, tmp_path):
    for path, needle in odd_inputs["preset"]:
        t0 = time.monotonic()
        res = sub(["preset", "validate", path], timeout=30)
        assert res.returncode == 1 and "Traceback" not in res.stderr
        line = res.stderr.splitlines()[0]
        assert line.startswith(f"{path}: ") and needle in line, res.stderr
        out = tmp_path / "a.png"
        res = sub(["render", *TINY, "--preset", path, "--out", out], timeout=30)
        assert res.returncode == 2
        one_error_line(res.stderr, f"{path}: {needle}")
        assert not out.exists() and time.monotonic() - t0 < 25  # neither blocked nor read it all


def test_a_scene_that_is_a_device_fifo_or_too_large_is_one_line_at_once(odd_inputs, tmp_path):
    for path, needle in odd_inputs["scene"]:
        res = sub(["render", path, *TINY, "--out", tmp_path / "a.png"], timeout=30)
        assert res.returncode == 2
        one_error_line(res.stderr, f"{path}: ", needle)


def test_read_limited_stops_at_the_cap_when_the_size_lies(tmp_path):
    """/proc files say 0 bytes; a file may grow: the chunked read stops at the cap."""
    assert fileio.read_limited("/proc/self/status", 1 << 20).startswith(b"Name:")
    with pytest.raises(fileio.InputError, match="larger than a preset may be"):
        fileio.read_limited("/proc/self/status", 10, "preset")


# --- issue 21, rows 4, 5, 13: --set says the real reason, the value as given, the table's spelling


@pytest.mark.parametrize(
    "assignment,reason",
    [
        ("s=1", "max_bands = 3 > s = 1: every band needs at least one sample; lower max_bands"),
        ("s=2", "max_bands = 3 > s = 2"),
        ("samples_per_band=0", "samples_per_band = 0: must be an integer in [1, 96]"),
    ],
)
def test_a_bad_sample_count_names_itself_not_the_scenes_scale(assignment, reason, capsys):
    code, _, err = run(["render", *TINY, "--set", assignment, "--out", "/tmp/unused.png"], capsys)
    assert code == 2
    line = one_error_line(err, reason)
    assert "--set r=" not in line and "m across" not in line


def test_a_value_just_past_its_range_is_shown_as_given(tmp_path, capsys):
    """k = 100.0001 was shown as 'k = 100' (rounded into the range it breaks); so for every
    bounded number in the table."""
    from app.params import TABLE

    checked = 0
    for p in TABLE:
        if p.type not in (int, float) or p.choices or p.step:
            continue
        for bound, past in ((p.hi, 1.000001), (p.lo, 0.999999)):
            if bound is None or bound == 0 or (p.type is int):
                continue
            value = repr(bound * past)
            argv = ["preset", "export", "--set", f"{p.name}={value}", "--out", tmp_path / "x.json"]
            code, _, err = run(argv, capsys)
            assert code == 2, (p.name, value)
            one_error_line(err, f"{p.name} = {value}: must be")
            checked += 1
    assert checked >= 15


@pytest.mark.parametrize(
    "assignment", ["normals=face ", "normals= face", "s=１２", "s=1_2", "k=٣", "k= 2", "s=12 "]
)
def test_set_takes_the_tables_spelling_only(assignment, tmp_path, capsys):
    name, _, value = assignment.partition("=")
    code, _, err = run(["preset", "export", "--set", assignment, "--out", tmp_path / "x"], capsys)
    assert code == 2
    one_error_line(err, f"{name} = {value!r}: must be")


# --- issue 21, row 6: lengths beyond float32 or the scene's scale -------------------------------


@pytest.mark.parametrize(
    "flags,needle",
    [
        (["--thickness", "1e300"], "--thickness 1e+300: beyond what the scene's scale allows"),
        (["--thickness", "2e5"], "at most 1.737e+05 m, 10000 × the 17.37 m diagonal"),
        (["--look-from", "1e30,0,0"], "1e+30 m from the scene, beyond what its scale allows"),
    ],
)
def test_errors_refuses_lengths_the_scene_cannot_hold(flags, needle, tmp_path, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy overflow on the way
        code, stdout, err = run(["errors", *TINY, *flags, "--out", tmp_path / "e"], capsys)
    assert code == 2
    one_error_line(err, needle)
    assert not (tmp_path / "e").exists()


def test_a_coordinate_beyond_float32_is_refused_by_the_parser(tmp_path):
    res = sub(["errors", *TINY, "--look-from", "1e40,0,0", "--out", tmp_path / "e"])
    assert res.returncode == 2 and "Traceback" not in res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert last.endswith(
        "argument --look-from: '1e40,0,0': beyond float32's range (±3.4e+38)"
        ", where the shaders work"
    ), last
    assert not (tmp_path / "e").exists()


# --- issue 21, row 7: the GUI self-test's --out -------------------------------------------------


@pytest.mark.parametrize("where", ["a file", "under a file", "read-only"])
def test_gui_selftest_out_that_cannot_be_a_folder_is_one_line(where, under_a_file, read_only):
    out = {
        "a file": under_a_file,
        "under a file": under_a_file / "results",
        "read-only": read_only / "results",
    }[where]
    cmd = [sys.executable, "-m", "app.commands.gui_selftest", "--out", str(out), "--null-platform"]
    cmd, fn = unprivileged(cmd) if where == "read-only" else (cmd, None)
    res = subprocess.run(
        cmd, capture_output=True, text=True, cwd=ROOT, env=env(), timeout=60, preexec_fn=fn
    )
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert lines[0].startswith(f"selftest: error: --out {out}: "), lines[0]
    needle = {"a file": "is a file", "under a file": "is a file", "read-only": "permission denied"}
    assert needle[where] in lines[0]


# --- issue 21, row 8: the real reason a folder cannot take a file --------------------------------


@pytest.fixture
def read_only_fs(tmp_path):
    """A tmpfs mounted read-only (EROFS, whoever writes), unmounted after."""
    yield from tmpfs(tmp_path / "rofs", "ro,size=64k", "EROFS")


@pytest.mark.parametrize("where", ["read-only file system", "/proc"])
def test_out_on_a_read_only_or_pseudo_file_system_names_it(where, request, capsys):
    folder = request.getfixturevalue("read_only_fs") if where != "/proc" else Path("/proc")
    out = folder / "x.npy"
    code, _, err = run(["render", *TINY, "--out", out], capsys)
    assert code == 2
    line = one_error_line(err, f"--out {out}: cannot write there: ")
    assert "bytes free" not in line and "room" not in line
    assert ("read-only file system" if where != "/proc" else "like /proc or /sys") in line


# --- issue 21, row 9: output that cannot reach stdout -------------------------------------------


@pytest.mark.parametrize("stdout", ["closed", "/dev/full"])
def test_bench_json_to_a_closed_or_full_stdout_fails_in_one_line(gl, stdout, tmp_path):
    argv = command(["bench", *TINY, "--repeat", "1", "--json"])
    if stdout == "closed":
        res = subprocess.run(
            argv,
            stdout=None,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
            env=env(tmp_path),
            timeout=120,
            preexec_fn=lambda: os.close(1),
        )
        why = "standard output: closed (>&-); the output was lost"
    else:
        with open("/dev/full", "w") as full:
            res = subprocess.run(
                argv, stdout=full, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env(tmp_path)
            )
        why = "standard output: No space left on device; the output was lost"
    assert res.returncode == 2, res.stderr
    one_error_line(res.stderr.replace("r = ", "notice: r = "), why)  # after the r = … line


# --- issue 21, row 14: errors --rays is bounded, and a long trace says how long -----------------


def test_errors_rays_past_the_bound_is_refused_before_any_work(tmp_path, capsys):
    from app.analysis import MAX_RAYS

    code, stdout, err = run(
        ["errors", *TINY, "--rays", "99999999", "--out", tmp_path / "e"], capsys
    )
    assert code == 2
    one_error_line(err, f"--rays 99999999: must be in [1, {MAX_RAYS}] rays per pixel")
    assert "r = " not in stdout and not (tmp_path / "e").exists()


def test_a_long_trace_without_a_bar_says_how_long_it_will_take(gl, tmp_path, capsys, monkeypatch):
    """Off a terminal there is no bar: the first pass's rate gives one line with the time
    left (here every trace counts as long)."""
    from app.analysis import reference

    monkeypatch.setattr(reference, "ESTIMATE_AFTER_S", -1.0)
    monkeypatch.setenv("AOSTUDIO_CACHE", str(tmp_path / "cache"))
    argv = ["errors", *TINY, "--algo", "alchemy", "--rays", "64", "--out", tmp_path / "e"]
    code, _, err = run(argv, capsys)
    assert code == 0, err
    told = [ln for ln in err.splitlines() if "to go (" in ln]
    assert told and all("of 64 rays/pixel done; Ctrl-C stops it)" in ln for ln in told), err
    assert re.fullmatch(
        r"(reference|screen truth) \w+ 32x18 64 rays.*: about \d+ s to go \(16 of 64 rays/pixel "
        r"done; Ctrl-C stops it\)",
        told[0],
    ), told


# --- issue 21, row 1 for the other results folders: errors and stability ------------------------

OTHER_FOLDERS = {
    # command line, its last file, a change that makes the new run differ
    "errors": (["errors", *TINY, "--algo", "alchemy", "--rays", "2"], "errors.json", "k=2"),
    "stability": (
        ["stability", *TINY, "--large", "none", "--algos", "alchemy", "--only", "plane d16"],
        "results.json",
        "k=2",
    ),
}


@pytest.mark.parametrize("name", sorted(OTHER_FOLDERS))
@pytest.mark.parametrize("at", ["last", fileio.MANIFEST])
def test_a_signal_during_the_last_writes_of_errors_and_stability_keeps_the_old_run(
    gl, tmp_path, name, at
):
    argv, last, change = OTHER_FOLDERS[name]
    folder = tmp_path / name
    res = sub([*argv, "--out", folder], tmp_path)
    assert res.returncode in (0, 1), res.stderr
    users_files(folder)
    before = snapshot(folder)
    proc = paused(
        [*argv, "--set", change, "--force", "--out", folder], last if at == "last" else at, tmp_path
    )
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.2)
    code, err = go_on(proc)
    assert code == 143 and err.endswith("aostudio: terminated\n"), err
    assert snapshot(folder) == before and beside(folder) == []
    res = sub([*argv, "--set", change, "--force", "--out", folder], tmp_path)  # and then whole
    assert res.returncode in (0, 1), res.stderr
    manifest = json.loads((folder / fileio.MANIFEST).read_text())
    assert set(snapshot(folder)) == {*manifest["files"], fileio.MANIFEST, "notes.txt", "mine/a.txt"}


def test_out_at_the_current_folder_is_refused(tmp_path, capsys, monkeypatch):
    """The swap would leave the shell in a folder that no longer exists."""
    (tmp_path / "cmp").mkdir()
    monkeypatch.chdir(tmp_path / "cmp")
    code, _, err = run([*COMPARE, "--out", ".", "--force"], capsys)
    assert code == 2
    one_error_line(err, "--out .: is the current folder (or holds it)")
    assert beside(tmp_path / "cmp") == [] and list((tmp_path / "cmp").iterdir()) == []


def test_errors_with_only_sky_in_view_is_one_line_before_the_work(tmp_path, capsys):
    argv = ["errors", *TINY, "--rays", "2", "--look-from", "0,100,0", "--look-at", "0,200,0.1"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 'Mean of empty slice' on the way
        code, _, err = run([*argv, "--out", tmp_path / "e"], capsys)
    assert code == 2
    one_error_line(err, "the camera sees no geometry (only sky)")
    assert not (tmp_path / "e").exists()


def test_a_second_tune_into_the_same_out_refuses_before_its_search(gl, tmp_path):
    out = tmp_path / "t" / "tuned.json"
    first = paused([*TUNE, "--budget-ms", "5", "--out", out], "tuned.json", tmp_path)
    try:
        second = sub([*TUNE, "--budget-ms", "5", "--out", out], tmp_path)
        assert second.returncode == 2
        line = one_error_line(
            second.stderr, f"--out {out}: another aostudio run (process {first.pid}) is writing"
        )
        assert "search" not in second.stderr, line  # refused before it
    finally:
        code, err = go_on(first)
    assert code in (0, 1), err
    assert sorted(p.name for p in out.parent.iterdir()) == [
        "tuned.json",
        "tuned.report.json",
        "tuned.shipped-tone.json",
    ]  # and no lock left


def test_motion_at_one_pixel_writes_null_not_nan_for_a_pair_with_nothing_covisible(tmp_path):
    """A pair with no co-visible point has no flicker: JSON null, not a NaN that json refuses
    (which ended the run with 'Out of range float values are not JSON compliant')."""
    r = sub(["motion", "--size", "1x1", "--frames", "2", "--rays", "0", "--out", tmp_path / "m"])
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "m" / "motion.json").read_text())
    for m in doc["methods"].values():
        assert m["flicker_per_pair"] == [None]
    assert (tmp_path / "m" / "motion.png").stat().st_size > 0


def test_motion_path_file_with_a_camera_beyond_the_scale_is_one_line(tmp_path, capsys):
    f = tmp_path / "far.json"
    f.write_text(json.dumps({"cameras": [{"look_from": [1e308, 2, 3], "look_at": [0, 0, 0]}]}))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy overflow warning on the way
        code, _, err = run(["motion", *TINY, "--path", f, "--out", tmp_path / "m"], capsys)
    assert code == 2
    one_error_line(err, f"--path {f}: cameras[0].look_from", "beyond what its scale allows")
    code, _, err = run(["motion", *TINY, "--path", "dolly:-1e30", "--out", tmp_path / "m"], capsys)
    assert code == 2
    one_error_line(err, "--path dolly:-1e30:", "beyond what its scale allows")


@pytest.mark.parametrize(
    "line, needle",
    [
        ('set = ["k=1000"]', "scenes[0].set[0]: k = 1000: must be a number in [0.01, 100]"),
        ('set = ["nope=3"]', "scenes[0].set[0]:"),
        ("cameras = [{look_from = [1e300, 2, 3]}]", "scenes[0].cameras[0].look_from:"),
    ],
)
def test_regress_manifest_values_are_checked_before_any_render(tmp_path, capsys, line, needle):
    """Once a FAIL per render and an empty baseline.json ('0 of 4 recorded')."""
    m = tmp_path / "m.toml"
    m.write_text(f'sizes = ["8x8"]\n{line}\n[[scenes]]\npath = "{DEFAULT_SCENE}"\n')
    code, out, err = run(
        ["regress", "record", m, "--out", tmp_path / "b", "--workers", "1"], capsys
    )
    assert code == 2
    one_error_line(err, f"{m}: {needle}")
    assert "FAIL" not in out and not (tmp_path / "b").exists()


def test_regress_shaders_missing_a_lib_file_is_named_by_the_users_folder(tmp_path, capsys):
    """The failure named the worker's temporary copy (/tmp/aostudio-shaders-N/<hash>/…), a
    folder the user never made."""
    m = tmp_path / "m.toml"
    m.write_text(
        'sizes = ["8x8"]\nmethods = ["gtao"]\nviews = ["raw"]\n'
        f'[[scenes]]\npath = "{DEFAULT_SCENE}"\n'
    )
    base = ["--workers", "1"]
    code, _, err = run(["regress", "record", m, "--out", tmp_path / "b", *base], capsys)
    assert code == 0, err
    shaders = tmp_path / "sh"
    shutil.copytree(ROOT / "shaders", shaders)
    (shaders / "lib" / "gtao_core.glsl").unlink()
    argv = ["regress", "check", m, "--baseline", tmp_path / "b", "--out", tmp_path / "r"]
    code, out, err = run([*argv, "--shaders", shaders, *base], capsys)
    assert code == 1, err
    assert f"{shaders}/lib/gtao_core.glsl" in out, out
    assert "aostudio-shaders-" not in out + err


@pytest.mark.parametrize(
    "flags, needle",
    [
        (["--target-error", "0.2", "--max-flicker", "inf"], "--max-flicker inf"),
        (["--budget-ms", "inf"], "--budget-ms inf"),
        (["--target-error", "nan"], "--target-error nan"),
    ],
)
def test_tune_limits_must_be_finite(tmp_path, capsys, flags, needle):
    code, out, err = run(["tune", *TINY, *flags, "--out", tmp_path / "t.json"], capsys)
    assert code == 2
    one_error_line(err, needle, "must be a finite number > 0")
    assert not (tmp_path / "t.json").exists()


def _edited(path: Path, edit) -> Path:
    g = json.loads(path.read_text())
    edit(g)
    path.write_text(json.dumps(g))
    return path


@pytest.mark.parametrize(
    "edit, needle",
    [
        (lambda g: g["bufferViews"][0].update(byteStride=2), "bufferView 0: byteStride 2 is less"),
        (lambda g: g["accessors"][0].update(count=-3), "accessors[0].count is negative (-3)"),
        (
            lambda g: (
                g["meshes"][0].update(weights=[1.0])
                or g["meshes"][0]["primitives"][0].update(targets=[{"POSITION": 1}])
            ),
            "accessor 1 (a morph target's POSITION) is 'SCALAR'; the spec says VEC3",
        ),
        (
            lambda g: (
                g["nodes"][0].update(
                    extensions={"EXT_mesh_gpu_instancing": {"attributes": {"TRANSLATION": 1}}}
                )
                or g.update(extensionsUsed=["EXT_mesh_gpu_instancing"])
            ),
            "accessor 1 (EXT_mesh_gpu_instancing TRANSLATION) is 'SCALAR'",
        ),
    ],
)
def test_gltf_accessors_read_wrongly_are_refused(tmp_path, capsys, edit, needle):
    """Each of these rendered (rc 0) geometry that is not the file's: an overlapping stride,
    a negative count, a SCALAR broadcast into a morph target's or an instance's xyz."""
    path = _edited(gltf_file(tmp_path), edit)
    code, _, err = run(["render", path, *TINY, "--out", tmp_path / "a.npy"], capsys)
    assert code == 2
    one_error_line(err, str(path), needle)
    assert not (tmp_path / "a.npy").exists()


def test_gltf_primitive_of_an_unknown_mode_is_not_counted_as_its_number(tmp_path, capsys):
    """mode 9 read as 'the file has only 9 primitives' (it has one)."""
    path = _edited(gltf_file(tmp_path), lambda g: g["meshes"][0]["primitives"][0].update(mode=9))
    code, _, err = run(["render", path, *TINY, "--out", tmp_path / "a.npy"], capsys)
    assert code == 2
    line = one_error_line(err, str(path), "mode-9 (no such glTF mode; 0..6)")
    assert "only 9 primitives" not in line


def test_params_table_columns_line_up(capsys):
    """gtao_max_radius_px (18 characters) and noise_step's default pushed their rows out of
    the 15- and 8-character columns."""
    code, out, _ = run(["params"], capsys)
    assert code == 0
    rows = out.splitlines()
    assert len({row.index(" default ") for row in rows}) == 1
    assert (
        len(
            {
                row.index(" default ") + 9 + row[row.index(" default ") + 9 :].index(" a ")
                for row in rows
                if " a number" in row
            }
        )
        == 1
    )


@pytest.mark.parametrize(
    "scenes, needle",
    [
        ('"oops"', "scenes: 'oops' is not a list"),  # was 'missing or empty'
        ('[{"path": "sub"}]', "scenes[0].path: 'sub' is a folder"),  # was 'no such file'
    ],
)
def test_regress_manifest_scenes_say_what_is_wrong(tmp_path, capsys, scenes, needle):
    (tmp_path / "sub").mkdir()
    m = tmp_path / "m.json"
    m.write_text(f'{{"sizes": ["8x8"], "scenes": {scenes}}}')
    code, _, err = run(["regress", "record", m, "--out", tmp_path / "b", "--workers", "1"], capsys)
    assert code == 2
    one_error_line(err, f"{m}: {needle}")


def test_regress_check_against_a_baseline_of_another_manifest_is_bad_input(tmp_path, capsys):
    """It read as a regression of every case ('not in the baseline: record it', exit 1)."""
    head = 'sizes = ["8x8"]\nmethods = ["alchemy"]\nviews = ["raw"]\n'
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(f'{head}[[scenes]]\npath = "{DEFAULT_SCENE}"\n')
    b.write_text(f'{head}cameras = [1]\n[[scenes]]\npath = "{DEFAULT_SCENE}"\n')
    w = ["--workers", "1"]
    code, _, err = run(["regress", "record", a, "--out", tmp_path / "base", *w], capsys)
    assert code == 0, err
    argv = ["regress", "check", b, "--baseline", tmp_path / "base", "--out", tmp_path / "r", *w]
    code, out, err = run(argv, capsys)
    assert code == 2
    one_error_line(err, f"--baseline {tmp_path / 'base'}: holds none of the 1 renders", str(a))
    assert not (tmp_path / "r").exists()


def test_render_falloff_choices_name_each_falloff_once():
    """GTAO's truth is 'ao': the usage read {ao,alchemy,vo,hbao,ao}."""
    r = sub(["render", "--help"])
    assert r.returncode == 0
    choices = re.search(r"--falloff \{([^}]*)\}", r.stdout).group(1).split(",")
    assert len(choices) == len(set(choices)) and "ao" in choices


def test_motion_needs_a_pair_of_frames(tmp_path, capsys):
    """One frame ran, and printed a view dependence of 0.0000 that measured nothing."""
    code, _, err = run(["motion", *TINY, "--frames", "1", "--out", tmp_path / "m"], capsys)
    assert code == 2
    one_error_line(err, "--frames 1: must be in [2, 1000]")
    f = tmp_path / "one.json"
    f.write_text(json.dumps({"cameras": [{"look_from": [4, 3, 5], "look_at": [0, 0, 0]}]}))
    code, _, err = run(["motion", *TINY, "--path", f, "--out", tmp_path / "m"], capsys)
    assert code == 2
    one_error_line(err, f"--path {f}: 1 camera; a motion needs at least 2")
    assert not (tmp_path / "m").exists()


@pytest.mark.parametrize("path", ["orbit:90", "pan"])
def test_motion_orbit_or_pan_of_a_camera_looking_straight_down_is_refused(tmp_path, capsys, path):
    """It ran as a static path and read flicker 0 for an 'orbit:90'."""
    argv = ["motion", *TINY, "--look-from", "0,10,0", "--look-at", "0,0,0", "--path", path]
    code, _, err = run([*argv, "--out", tmp_path / "m"], capsys)
    assert code == 2
    one_error_line(err, f"--path {path}: the camera looks straight down", "no frame would differ")


def test_stability_at_a_thumbnail_size_does_not_fail_the_clamp_it_cannot_see(tmp_path, capsys):
    """At 64x36 r′_max is 9 px: HBAO's and GTAO's few taps within it darken the floor by less
    than the check's 0.05, and 'touching the near plane' FAILed (exit 1) although the clamp
    held. Now n/a, saying why; at 320x180 the same case still passes on its numbers."""
    argv = ["stability", "--algos", "hbao,gtao", "--only", "touching", "--large", "none"]
    code, out, _ = run([*argv, "--size", "64x36", "--out", tmp_path / "s"], capsys)
    assert code == 0, out
    assert "2 checks: 0 pass, 2 n/a, 0 FAIL" in out
    report = (tmp_path / "s" / "report.md").read_text()
    assert "too few px within reach" in report and "the clamp held" in report


# --- --algo: one spelling, one meaning of an empty list -------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["motion", DEFAULT_SCENE, "--algo", ""],
        ["sweep", DEFAULT_SCENE, "--algo", ""],
        ["errors", DEFAULT_SCENE, "--algo", " , "],
        ["bench", DEFAULT_SCENE, "--algo", ""],
        ["stability", "--algo", ""],
        ["stability", "--algos", ""],
        ["render", DEFAULT_SCENE, "--algo", ""],
        ["tune", DEFAULT_SCENE, "--algo", ""],
    ],
    ids=lambda a: " ".join(str(x) for x in a[:1] + a[-2:-1]),
)
def test_an_empty_algo_list_is_refused_in_every_command_naming_the_methods(argv, tmp_path, capsys):
    """motion read --algo '' as every method, stability --algos '' too; sweep refused it."""
    from app.algorithms import ALGOS

    out = [] if argv[0] in ("bench", "tune", "render") else ["--out", tmp_path / "o"]
    if argv[0] == "render":
        out = ["--out", tmp_path / "a.png"]
    if argv[0] == "tune":
        out = ["--out", tmp_path / "t.json"]
    try:
        code, _, err = run([*argv, *TINY, *out], capsys)
    except SystemExit as e:  # argparse's choices (render, tune): usage, then its error line
        code, err = e.code, capsys.readouterr().err
        errors = [ln for ln in err.splitlines() if ": error: " in ln]
        assert len(errors) == 1 and "invalid choice: ''" in errors[0], err
        assert all(a in errors[0] for a in ALGOS), err
    else:
        one_error_line(err, "names no method", *ALGOS)
    assert code == 2
    assert not (tmp_path / "o").exists()


def test_stability_takes_algo_and_keeps_algos_as_its_alias(tmp_path, capsys):
    code, _, err = run(["stability", "--algo", "nope", *TINY, "--out", tmp_path / "o"], capsys)
    assert code == 2
    one_error_line(err, "--algo 'nope'", "alchemy")
    for spelling in ("--algo", "--algos"):
        args = cli.build_parser().parse_args(["stability", spelling, "vo,hbao", "--out", "x"])
        assert args.algo == "vo,hbao"


@pytest.mark.parametrize("key", ["methods", "views"])
def test_regress_manifest_empty_methods_or_views_are_refused(tmp_path, capsys, key):
    """ "methods": [] recorded a baseline of nothing and passed every check."""
    m = tmp_path / "m.json"
    m.write_text(f'{{"sizes": ["8x8"], "{key}": [], "scenes": [{{"path": "{DEFAULT_SCENE}"}}]}}')
    code, _, err = run(["regress", "record", m, "--out", tmp_path / "b", "--workers", "1"], capsys)
    assert code == 2
    one_error_line(err, str(m), f"{key}: [] names none", "alchemy" if key == "methods" else "'")
