"""Outputs: checked before the work, written atomically, and results folders kept honest.

- :func:`check_output` / :func:`check_folder`: what every command calls on its ``--out`` (and
  ``--screenshot``) before it does any work. The parent must be a folder (or creatable under
  one), writable, with room for a temporary file; otherwise :class:`OutputError`, one line
  naming the path and the reason.
- :func:`atomic_write`: a temporary file ``.NAME.*.tmp`` in the same folder, fsync, rename,
  fsync the folder. A crash, a full disk, Ctrl-C or SIGTERM mid-write leaves the previous file
  intact, never a truncated one, and no temporary file behind (app/interrupts.py turns SIGTERM
  into an exception that the cleanup sees). Temporary files that a killed run left beside the
  target (``.NAME.<pid>.*.tmp`` of a process that is gone, or any older than this process)
  are removed by the next write to the same path. A failure is an :class:`OutputError` that
  says the previous file is unchanged.
- :class:`ResultsFolder`: a command that fills a folder (compare, sweep, stability) refuses a
  folder holding earlier results unless ``force``, and when it replaces them removes the files
  of the previous run that this run did not write again, listed in the manifest
  ``.aostudio-results.json`` it leaves there; it never removes a file the tool did not write.
"""

from __future__ import annotations

import errno
import glob
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

TOOL = "alchemy-ao-studio"
MANIFEST = ".aostudio-results.json"
TMP_SUFFIX = ".tmp"


class OutputError(OSError):
    """An output that cannot be written. The message is one line: the path and why (and, for a
    failed write, that the previous file is unchanged)."""

    def __init__(self, message: str, why: str | None = None):
        super().__init__(message)
        self.message = message
        self.why = why or message  # the reason alone, for a caller that words it itself

    def __str__(self) -> str:
        return self.message


_REASONS = {
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.EROFS: "read-only file system",
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EISDIR: "is a folder",
    errno.ENAMETOOLONG: "file name too long",
    errno.EEXIST: "a file is in the way",
}


def reason(exc: OSError) -> str:
    """A few words for an OSError, without the path (the caller names it)."""
    if isinstance(exc, OutputError):
        return exc.message
    return _REASONS.get(exc.errno, exc.strerror or str(exc) or type(exc).__name__)


def _default_mode() -> int:
    """0666 minus the umask: the permissions open() would give, not mkstemp's private 0600."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _fsync_dir(folder: Path) -> None:
    """Make the rename itself durable (best effort: not every file system allows it)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# -- checking before the work --------------------------------------------------------------------


def _existing_folder(path: Path, what: str, shown: Path) -> Path:
    """The nearest existing folder at or above ``path``; OutputError if a file is in the way."""
    p = path
    while True:
        try:
            p.stat()
        except FileNotFoundError:
            if p.parent == p:
                raise OutputError(f"{what} {shown}: no folder to create it in") from None
            p = p.parent
            continue
        except NotADirectoryError:
            p = p.parent
            continue
        except OSError as exc:
            raise OutputError(f"{what} {shown}: cannot use {p} ({reason(exc)})") from None
        if os.path.isdir(p):
            return p
        raise OutputError(f"{what} {shown}: {p} is a file, not a folder")


def _probe(folder: Path, name: str, what: str, shown: Path, need: int) -> None:
    """Create, fill and remove a temporary file in ``folder``: permission and room."""
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        free = None
    if free is not None and need > free:
        raise OutputError(
            f"{what} {shown}: not enough room in {folder} ({free:,} bytes free, about "
            f"{need:,} needed)"
        )
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{name}.{os.getpid()}.", suffix=TMP_SUFFIX, dir=folder)
        try:
            os.write(fd, b"\0" * max(1, min(int(need), 1 << 20)))
        finally:
            os.close(fd)
    except OSError as exc:
        where = "" if folder == shown.parent or folder == shown else f" (in {folder})"
        raise OutputError(f"{what} {shown}: cannot write there{where}: {reason(exc)}") from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def check_output(path: str | Path, what: str = "--out", need: int = 0) -> Path:
    """Raise :class:`OutputError` unless a file can be written at ``path``: not a folder, its
    parent a folder (or missing under one) that is writable with room for ``need`` bytes."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{what} {path}: is a folder; give a file name")
    if path.exists() and not path.is_file():
        raise OutputError(f"{what} {path}: is not a regular file")
    folder = _existing_folder(path.parent, what, path)
    _probe(folder, path.name, what, path, need)
    return path


def check_folder(path: str | Path, what: str = "--out", need: int = 0) -> Path:
    """Raise :class:`OutputError` unless ``path`` is (or can be created as) a writable folder."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{what} {path}: is a file, not a folder")
    folder = _existing_folder(path, what, path)
    _probe(folder, path.name or "out", what, path, need)
    return path


# -- atomic writes -------------------------------------------------------------------------------


def _process_start() -> float:
    """When this process started (seconds since the epoch; a little early rather than late)."""
    started = time.time()
    try:
        with open("/proc/self/stat", encoding="ascii") as f:
            ticks = int(f.read().rpartition(")")[2].split()[19])
        with open("/proc/stat", encoding="ascii") as f:
            boot = next(int(line.split()[1]) for line in f if line.startswith("btime"))
        return min(started, boot + ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError, StopIteration):
        return started


PROCESS_START = _process_start()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: another user's process, running
        return True
    return True


def _tmp_prefix(path: Path) -> str:
    """``.NAME.<pid>.``: the writer's process id tells a killed run's file from a live one's."""
    return f".{path.name}.{os.getpid()}."


def stale_temporaries(path: str | Path) -> list[Path]:
    """Temporary files that an earlier, killed write to ``path`` left beside it: those of a
    process that no longer runs, and any other ``.NAME.*.tmp`` older than this process."""
    path = Path(path)
    name = f".{glob.escape(path.name)}.*{TMP_SUFFIX}"
    pattern = os.path.join(glob.escape(str(path.parent)), name)
    out = []
    for found in glob.glob(pattern):
        middle = os.path.basename(found)[len(path.name) + 2 : -len(TMP_SUFFIX)]
        pid = middle.partition(".")[0]
        try:
            if pid.isdigit() and int(pid) != os.getpid():
                stale = not _alive(int(pid))
            else:
                stale = os.stat(found).st_mtime < PROCESS_START
        except OSError:
            continue
        if stale:
            out.append(Path(found))
    return out


def _remove_stale(path: Path) -> None:
    for tmp in stale_temporaries(path):
        try:
            tmp.unlink()
        except OSError:
            pass


_journals: list[list[Path]] = []


@contextmanager
def journal() -> Iterator[list[Path]]:
    """Collect the paths that :func:`atomic_write` writes inside the block."""
    written: list[Path] = []
    _journals.append(written)
    try:
        yield written
    finally:
        _journals.remove(written)


def _write_failed(path: Path, exc: OSError) -> OutputError:
    kept = "the previous file is unchanged" if path.exists() else "nothing was written"
    why = reason(exc)
    return OutputError(f"{path}: could not write it ({why}); {kept}", why)


def atomic_write(path: str | Path, write: Callable[[str], None], mode: int | None = None) -> Path:
    """Call ``write(tmp_path)`` to fill a temporary file beside ``path``, then move it there.

    On any failure, Ctrl-C and SIGTERM included, the temporary file is removed and ``path`` is
    untouched; an OSError becomes a one-line :class:`OutputError`."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{path}: cannot create its folder ({reason(exc)})") from None
    _remove_stale(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=_tmp_prefix(path), suffix=TMP_SUFFIX, dir=path.parent)
        os.close(fd)
    except OSError as exc:
        raise _write_failed(path, exc) from None
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fchmod(f.fileno(), _default_mode() if mode is None else mode)
            os.fsync(f.fileno())
        os.replace(tmp, path)
        tmp = None
        _fsync_dir(path.parent)
    except OutputError:
        raise
    except OSError as exc:
        raise _write_failed(path, exc) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    for written in _journals:
        written.append(path)
    return path


def atomic_write_bytes(path: str | Path, data: bytes, mode: int | None = None) -> Path:
    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(data)

    return atomic_write(path, write, mode)


def atomic_write_text(path: str | Path, text: str, mode: int | None = None) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"), mode)


# -- results folders -----------------------------------------------------------------------------


class ResultsFolder:
    """The ``--out DIR`` of a command that writes several files (compare, sweep, stability).

    ``outputs``: glob patterns (relative to the folder) of what the command writes, used to
    recognise earlier results in a folder without a manifest (a run before manifests existed);
    only files a manifest lists are ever removed, so an unrelated file never is. Call
    :meth:`check` before the work, write through :func:`atomic_write` inside :meth:`writing`,
    then :meth:`finish`."""

    def __init__(
        self,
        folder: str | Path,
        command: str,
        outputs: Iterable[str],
        force: bool = False,
        what: str = "--out",
    ):
        self.folder = Path(folder)
        self.command = command
        self.outputs = tuple(outputs)
        self.force = force
        self.what = what
        self.previous: list[Path] = []  # earlier results found by check()
        self.listed: list[Path] = []  # those a manifest of ours lists: the ones finish() removes
        self.previous_command: str | None = None

    def _manifest(self) -> Path:
        return self.folder / MANIFEST

    def _listed(self) -> list[Path]:
        """The files our manifest in the folder lists (and the manifest itself)."""
        manifest = self._manifest()
        if not manifest.is_file():
            return []
        found = [manifest]
        try:
            doc = json.loads(manifest.read_text(encoding="utf-8"))
            if doc.get("tool") == TOOL:
                self.previous_command = str(doc.get("command") or "")
                found += [self.folder / f for f in doc.get("files", []) if isinstance(f, str)]
        except (OSError, ValueError, AttributeError):
            pass
        return self._inside(found)

    def _inside(self, found: Iterable[Path]) -> list[Path]:
        inside, seen = [], set()
        root = self.folder.resolve()
        for p in found:
            try:
                rp = p.resolve()
            except OSError:
                continue
            if rp in seen or not rp.is_relative_to(root) or rp == root:
                continue
            if p.is_file() or p.is_symlink():
                seen.add(rp)
                inside.append(p)
        return sorted(inside)

    def check(self) -> None:
        """Before the work: a writable folder, and no earlier results in it unless ``force``."""
        check_folder(self.folder, self.what)
        if not self.folder.is_dir():
            return
        self.listed = self._listed()
        named = [Path(p) for pattern in self.outputs for p in glob.glob(str(self.folder / pattern))]
        self.previous = self._inside([*self.listed, *named])
        if self.previous and not self.force:
            by = f"aostudio {self.previous_command}" if self.previous_command else "aostudio"
            names = [str(p.relative_to(self.folder)) for p in self.previous if p.name != MANIFEST]
            shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
            raise OutputError(
                f"{self.what} {self.folder}: holds earlier results of {by} ({shown or MANIFEST});"
                " pass --force to replace them, or choose another folder"
            )

    @contextmanager
    def writing(self) -> Iterator[list[Path]]:
        """Record what the command writes (every :func:`atomic_write` inside the block)."""
        with journal() as written:
            yield written

    def finish(self, written: Iterable[str | Path]) -> Path:
        """Remove the earlier run's files that this run did not write again, then write the
        manifest listing this run's files. Returns the manifest's path."""
        root = self.folder.resolve()
        mine = set()
        for p in written:
            rp = Path(p).resolve()
            if rp.is_relative_to(root) and rp != root:
                mine.add(rp)
        manifest = self._manifest()
        emptied = set()
        for p in self.listed:
            rp = p.resolve()
            if rp in mine or p == manifest:
                continue
            try:
                p.unlink()
                emptied.add(p.parent)
            except OSError:
                pass
        for d in sorted(emptied, key=lambda d: len(d.parts), reverse=True):
            if d.resolve() != root:
                try:
                    d.rmdir()  # only if empty
                except OSError:
                    pass
        files = sorted(str(p.relative_to(root)) for p in mine if p.name != MANIFEST)
        doc = {"tool": TOOL, "command": self.command, "files": files}
        return atomic_write_text(manifest, json.dumps(doc, indent=1) + "\n")
