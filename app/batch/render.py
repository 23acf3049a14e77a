"""One regression render, on whichever process runs it: a worker of a Dask cluster or the
command's own process.

What travels to the worker is a :class:`Task`: the unit (scene path, camera, preset, method,
size, views), the shader sources as text (so a worker needs no copy of ``--shaders DIR``; it
writes them once per source hash into its temporary folder), the preset's text and the content
key. The scene is read from its path: workers of a cluster need the library at the same path
(docs/regress.md). Each worker thread opens its EGL context once and keeps it, with one
program cache per shader set, so a worker compiles each program once per run.

A case whose shader does not compile, or whose scene cannot be read, comes back as a
:class:`UnitResult` with ``error`` set (the compiler's message), never as an exception: one
broken case must not stop a library's run.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import tempfile
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from app import SHADER_DIR
from app.batch.manifest import Unit

SHADER_SUFFIXES = (".frag", ".vert", ".glsl", ".comp", ".geom")
MAX_SHADER_BYTES = 16 << 20  # a shader folder is text; more than this is the wrong folder
SCENES_KEPT = 3  # per worker thread: the scenes of consecutive tasks are often the same


@dataclass(frozen=True)
class ShaderSet:
    """The text of every shader file under a folder, and its hash (the provenance)."""

    files: tuple[tuple[str, str], ...]  # (path relative to the folder, text), sorted
    digest: str
    origin: str  # the folder they were read from (for the report)

    @property
    def shipped(self) -> bool:
        return Path(self.origin).resolve() == SHADER_DIR.resolve()


def read_shaders(root: str | Path | None = None) -> ShaderSet:
    """Read the shader files under ``root`` (default: the shipped ``shaders/``). A missing
    folder, or one without the shipped entry files, is a ValueError naming it."""
    root = Path(root) if root is not None else SHADER_DIR
    if not root.is_dir():
        raise ValueError(f"--shaders {root}: not a folder; give a copy of shaders/")
    files, total = [], 0
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.suffix in SHADER_SUFFIXES:
            text = p.read_text(encoding="utf-8", errors="replace")
            total += len(text)
            if total > MAX_SHADER_BYTES:
                raise ValueError(f"--shaders {root}: over {MAX_SHADER_BYTES:,} bytes of shaders")
            files.append((p.relative_to(root).as_posix(), text))
    missing = [f.name for f in SHADER_DIR.glob("*.frag") if not (root / f.name).is_file()]
    if missing:
        raise ValueError(
            f"--shaders {root}: no {', '.join(sorted(missing)[:3])}; give a copy of the whole "
            "shaders/ folder (entry files and lib/)"
        )
    h = hashlib.sha256()
    for name, text in files:
        h.update(name.encode() + b"\0" + text.encode() + b"\0")
    return ShaderSet(tuple(files), h.hexdigest(), str(root))


@dataclass(frozen=True)
class Task:
    unit: Unit
    shaders: ShaderSet
    preset_text: str | None
    key: str  # the content key (app.batch.cache.unit_key)


@dataclass
class UnitResult:
    unit_id: str
    key: str
    # view → float32; on its way back from a worker the lit view is its uint8 sRGB (a quarter
    # of the bytes, the same values) until :func:`unpacked` turns it into float32.
    images: dict[str, np.ndarray] = field(default_factory=dict)
    error: str | None = None  # the compiler's (or the loader's) message
    error_kind: str | None = None  # "shader" | "scene" | "setup"
    provenance: dict = field(default_factory=dict)
    seconds: float = 0.0
    cached: bool = False


# -- the per-thread state of a worker -----------------------------------------------------------
_local = threading.local()


def _state():
    if not hasattr(_local, "ctx"):
        from app.gl.context import create_context, renderer_name
        from app.presets import generator

        _local.ctx = create_context()
        # Asked once per worker thread, not per render (the tool version reads the package
        # metadata: ~2 ms, a tenth of a thumbnail render).
        _local.renderer = renderer_name(_local.ctx)
        _local.tool = generator()
        _local.programs = {}  # shader digest → ProgramCache
        _local.scenes = OrderedDict()  # (path, mtime, size) → Scene
        _local.pipelines = OrderedDict()  # (scene key, shader digest) → Pipeline
    return _local


def worker_context():
    """This worker thread's EGL context, opened on first use and kept (for any batch task;
    use it inside ``with ctx:`` so it is current)."""
    return _state().ctx


def _shader_root(shaders: ShaderSet) -> Path:
    """The shaders as files, once per digest per machine (a worker on another machine gets
    its own copy); written to a temporary folder and renamed, so a reader never sees half."""
    if shaders.shipped and Path(shaders.origin).is_dir():
        return Path(shaders.origin)
    base = Path(tempfile.gettempdir()) / f"aostudio-shaders-{os.getuid()}"
    root = base / shaders.digest[:32]
    if root.is_dir():
        return root
    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=base))
    for name, text in shaders.files:
        p = tmp / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    try:
        os.rename(tmp, root)
    except OSError:  # another process of this machine got there first: theirs is the same
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
    return root


def _programs(st, shaders: ShaderSet):
    from app.gl.programs import ProgramCache

    cache = st.programs.get(shaders.digest)
    if cache is None:
        cache = st.programs[shaders.digest] = ProgramCache(st.ctx, root=_shader_root(shaders))
    return cache


def _scene(st, path: Path):
    """(key, scene): loaded once per worker thread while its next tasks use it."""
    from app.frontend import load_scene_arg

    stat = path.stat()
    key = (str(path), stat.st_mtime_ns, stat.st_size)
    entry = st.scenes.get(key)
    if entry is None:
        entry = st.scenes[key] = caught_warnings(load_scene_arg, path)
        while len(st.scenes) > SCENES_KEPT:
            st.scenes.popitem(last=False)
    st.scenes.move_to_end(key)
    scene, warned = entry
    return key, scene, warned


def caught_warnings(fn, *args, **kwargs):
    """(fn(...), the messages of the warnings it raised): a worker's warnings travel back
    with its result, for the client to name once, instead of going to the worker's stderr."""
    import warnings

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        value = fn(*args, **kwargs)
    return value, list(dict.fromkeys(str(w.message) for w in seen))


def _pipeline(st, scene_key, scene, shaders: ShaderSet, size, params):
    """A pipeline for the scene and shader set, kept between tasks: its mesh buffers are
    uploaded once, and a new size or parameter set only reallocates targets or recompiles
    (through the program cache) as Pipeline.set_params and resize decide."""
    from app.pipeline import Pipeline

    key = (scene_key, shaders.digest)
    pipe = st.pipelines.pop(key, None)
    if pipe is None:
        pipe = Pipeline(st.ctx, scene, size, params, programs=_programs(st, shaders))
    else:
        pipe.set_params(params)
        if tuple(pipe.size) != tuple(size):
            pipe.resize(size)
    return key, pipe


def _keep(st, key, pipe) -> None:
    st.pipelines[key] = pipe
    while len(st.pipelines) > SCENES_KEPT:
        st.pipelines.popitem(last=False)[1].release()


def _preset_file(text: str) -> Path:
    digest = hashlib.sha256(text.encode()).hexdigest()[:32]
    base = Path(tempfile.gettempdir()) / f"aostudio-presets-{os.getuid()}"
    path = base / f"{digest}.json"
    if not path.is_file():
        from app.fileio import atomic_write_text

        atomic_write_text(path, text)
    return path


def renderer() -> str:
    """This worker thread's GL renderer string. Readies the worker on the way: opens its
    context (which it then keeps) and imports what a render needs (trimesh, the passes)."""
    import app.frontend  # noqa: F401
    import app.pipeline  # noqa: F401
    import app.scene  # noqa: F401
    from app.gl.context import renderer_name

    return renderer_name(_state().ctx)


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    return value


def render_units(tasks: list[Task]) -> list[UnitResult]:
    """Several renders in one task: a cluster's round trip per task is milliseconds, and
    more under load, against a thumbnail render's tens of milliseconds."""
    return [render_unit(t) for t in tasks]


def render_unit(task: Task) -> UnitResult:
    """Render one unit's views (float32: A for raw and filtered; lit as uint8 sRGB, which
    :func:`unpacked` makes RGB in [0, 1] where the result arrives)."""
    t0 = time.perf_counter()
    unit = task.unit
    out = UnitResult(unit.id, task.key)
    st = _state()
    notes: list[str] = []
    out.provenance = {
        "shader_hash": task.shaders.digest,
        "renderer": st.renderer,
        "tool": st.tool,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "lp_num_threads": os.environ.get("LP_NUM_THREADS"),
    }
    # Current for the render, the previous context current again after: another context
    # created in this thread meanwhile (a test's, a second command's) must not leave ours idle.
    with st.ctx:
        _render(task, st, out, notes)
    out.seconds = time.perf_counter() - t0
    json.dumps(out.provenance)  # fail here, on the worker, if it cannot be written later
    return out


def unpacked(result: UnitResult) -> UnitResult:
    """The result with every view float32 (lit: its uint8 sRGB / 255, the values the shader
    wrote), done where the result arrives so that less travels from a worker."""
    for view, img in result.images.items():
        if img.dtype == np.uint8:
            result.images[view] = img.astype(np.float32) / 255.0
    return result


def llvmpipe_threads() -> int:
    """How many llvmpipe rasterizer threads this process runs (Linux; 0 elsewhere): the
    benchmark shows with it that each worker got the LP_NUM_THREADS share it was given."""
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return 0
    n = 0
    for t in tasks:
        try:
            with open(f"/proc/self/task/{t}/comm", encoding="ascii", errors="replace") as f:
                n += f.read().startswith("llvmpipe-")
        except OSError:
            pass
    return n


def _render(task: Task, st, out: UnitResult, notes: list[str]) -> None:
    from app.frontend import resolve_camera, resolve_params
    from app.gl.programs import ShaderCompileError
    from app.gl.shader_source import ShaderSourceError

    unit = task.unit
    stage = "scene"
    try:
        scene_key, scene, warned = _scene(st, unit.scene)
        out.provenance["scene_warnings"] = warned
        stage = "setup"
        cam = unit.camera
        camera = resolve_camera(
            scene, unit.size, index=cam.index, look_from=cam.look_from, look_at=cam.look_at,
            fov=cam.fov,
        )  # fmt: skip
        preset = _preset_file(task.preset_text) if task.preset_text is not None else None
        params = resolve_params(scene, preset, unit.sets, say=notes.append, camera=camera)
        out.provenance["params"] = {k: _jsonable(v) for k, v in dict(params).items()}
        out.provenance["notices"] = notes
        stage = "shader"
        key, pipe = _pipeline(st, scene_key, scene, task.shaders, unit.size, params)
        try:
            pipe.render(camera, algos=(unit.method,))
            for view in unit.views:
                if view == "lit":
                    out.images[view] = np.ascontiguousarray(pipe.image("lit", algo=unit.method))
                else:
                    img = pipe.read_ao(view, algo=unit.method)
                    out.images[view] = np.ascontiguousarray(img, dtype=np.float32)
        except BaseException:
            pipe.release()  # a half-configured pipeline is not kept
            raise
        _keep(st, key, pipe)
    except (ShaderCompileError, ShaderSourceError) as exc:
        # Named by the user's folder, not the worker's temporary copy of it.
        text = str(exc).replace(str(_shader_root(task.shaders)), task.shaders.origin)
        out.error, out.error_kind = text, "shader"
    except Exception as exc:  # noqa: BLE001 (one broken case must not end a library's run)
        out.error, out.error_kind = f"{type(exc).__name__}: {exc}", stage
        if stage == "shader":
            out.error_kind = "render"
