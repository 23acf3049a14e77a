"""Outputs: checked before the work, written atomically, and results folders kept honest;
inputs read with a cap.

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
- :func:`together`: several files replaced as a set (tune's three), or none of them.
- :class:`ResultsFolder`: a command that fills a folder (compare, sweep, stability, errors,
  motion, regress) refuses a folder holding earlier results unless ``force``, builds the new
  run beside it and swaps it in whole (the old run or the new one, file for file, never a
  mix), carrying over the files its manifest ``.aostudio-results.json`` does not list; it
  never removes a file the tool did not write. A lock (:func:`exclusive` for single files)
  makes a second run into the same place refuse.
- :func:`read_limited`: a regular input file, read in chunks up to a cap (presets, scenes).
- The probe names a read-only file system, or one that holds no files (/proc), as such.
"""

from __future__ import annotations

import atexit
import errno
import glob
import json
import os
import shutil
import stat
import sys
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

    def __init__(self, message: str, why: str | None = None, path: Path | None = None):
        super().__init__(message)
        self.message = message
        self.why = why or message  # the reason alone, for a caller that words it itself
        self.path = path  # the file that could not be written, where there is one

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
    errno.EFBIG: "larger than the file size limit (ulimit -f)",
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
    """Create, fill and remove a temporary file in ``folder``: permission and room. A
    read-only file system, or one that holds no files (/proc, /sys), is named as such before
    the room is counted (its 'free' bytes say nothing)."""
    try:
        fs = os.statvfs(folder)
    except OSError:
        fs = None
    where = "" if folder == shown.parent or folder == shown else f" (in {folder})"
    if fs is not None and fs.f_flag & os.ST_RDONLY:
        raise OutputError(f"{what} {shown}: cannot write there{where}: read-only file system")
    if fs is not None and fs.f_blocks == 0 and fs.f_files == 0:
        raise OutputError(
            f"{what} {shown}: cannot write there{where}: not a file system for files (like "
            "/proc or /sys); choose a folder on a disk"
        )
    free = None if fs is None else fs.f_bavail * fs.f_frsize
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


# -- bounded reads -------------------------------------------------------------------------------

READ_CHUNK = 1 << 20


class InputError(ValueError):
    """An input that is not a regular file, or larger than its cap. The message is the reason
    only; the caller names the file (PresetError, SceneError)."""


def read_limited(path: str | Path, limit: int, what: str = "file") -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them, else
    :class:`InputError`. Opened without blocking (a FIFO does not wait for a writer), refused
    unless regular (``/dev/zero``, a FIFO, a socket), its size checked before reading, and
    read in 1 MiB chunks up to the cap (a file that grows, or a /proc file claiming 0 bytes,
    stops there; a Ctrl-C is seen between chunks). Other OSErrors pass through."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = (
                "a device"
                if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
                else "a FIFO"
                if stat.S_ISFIFO(st.st_mode)
                else "a folder"
                if stat.S_ISDIR(st.st_mode)
                else "a socket"
            )
            raise InputError(f"is {kind}, not a regular file; give a {what} file")
        too_big = f"is larger than a {what} may be ({limit:,} bytes)"
        if st.st_size > limit:
            raise InputError(f"{too_big}: {st.st_size:,} bytes")
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, READ_CHUNK)
            if not chunk:
                break
            total += len(chunk)
            if total > limit:
                raise InputError(too_big)
            chunks.append(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)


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
_batches: list[list[tuple[str, Path]]] = []  # (temporary file, target) held by together()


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
    return OutputError(f"{path}: could not write it ({why}); {kept}", why, path)


def atomic_write(path: str | Path, write: Callable[[str], None], mode: int | None = None) -> Path:
    """Call ``write(tmp_path)`` to fill a temporary file beside ``path``, then move it there.

    On any failure, Ctrl-C and SIGTERM included, the temporary file is removed and ``path`` is
    untouched; an OSError becomes a one-line :class:`OutputError`."""
    path = _redirected(Path(path))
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
        if _batches:  # together(): renamed with the others at the end of the block
            _batches[-1].append((tmp, path))
            tmp = None
            return path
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


@contextmanager
def together() -> Iterator[None]:
    """Files that belong together (tune's preset, its shipped-tone twin and its report): every
    :func:`atomic_write` inside the block fills its temporary file, and only when the block
    ends are they all renamed into place, one after another with SIGINT and SIGTERM held. A
    failure (a full disk on the last file), Ctrl-C or SIGTERM before that leaves every file
    as it was and no temporary file behind. (A SIGKILL during the renames themselves, a few
    microseconds, can leave some renamed; a crash cannot be held.)"""
    from app.interrupts import deferred, raise_held

    batch: list[tuple[str, Path]] = []
    _batches.append(batch)
    done = 0
    try:
        try:
            yield
        finally:
            _batches.remove(batch)
        with deferred():
            raise_held()
            for tmp, path in batch:
                try:
                    os.replace(tmp, path)
                except OSError as exc:
                    raise _write_failed(path, exc) from None
                done += 1
            for folder in {path.parent for _, path in batch}:
                _fsync_dir(folder)
    finally:
        for tmp, _ in batch[done:]:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    for path in [p for _, p in batch]:
        for written in _journals:
            written.append(path)


def atomic_write_bytes(path: str | Path, data: bytes, mode: int | None = None) -> Path:
    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(data)

    return atomic_write(path, write, mode)


def atomic_write_text(path: str | Path, text: str, mode: int | None = None) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"), mode)


# -- results folders -----------------------------------------------------------------------------

LOCK_SUFFIX = ".aostudio-lock"
STAGING_TAG = ".aostudio-new."  # .NAME.aostudio-new.<pid>: a run being built beside NAME
OLD_TAG = ".aostudio-old."  # .NAME.aostudio-old.<pid>: the run replaced, until it is removed
RENAME_EXCHANGE = 2  # renameat2(2) flag: swap two paths in one step


def _exchange(a: Path, b: Path) -> bool:
    """Swap the folders ``a`` and ``b`` atomically (Linux renameat2); False where the system
    or the file system cannot, so the caller falls back to two renames."""
    import ctypes

    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    at_fdcwd = -100
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(a))


def _files(root: Path) -> list[str]:
    """Every non-folder entry under ``root``, as relative POSIX paths (links not followed)."""
    out = []
    for base, dirs, names in os.walk(root):
        rel = Path(base).relative_to(root)
        out += [(rel / n).as_posix() for n in names]
        out += [(rel / d).as_posix() for d in dirs if os.path.islink(os.path.join(base, d))]
    return sorted(out)


def _manifest_files(folder: Path) -> set[str] | None:
    """The files our manifest in ``folder`` lists (None: no manifest of ours there)."""
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("tool") != TOOL:
        return None
    return {Path(f).as_posix() for f in doc.get("files", []) if isinstance(f, str)}


def _remove_empty_dirs(root: Path, keep_root: bool = True) -> None:
    for base, _dirs, _names in sorted(os.walk(root), key=lambda t: -len(Path(t[0]).parts)):
        if keep_root and Path(base) == root:
            continue
        try:
            os.rmdir(base)  # only if empty
        except OSError:
            pass


def _unlink(path: Path) -> None:
    try:
        path.unlink()
    except FileNotFoundError:
        pass


def _take_lock(lock: Path, shown: str, instead: str = "another folder") -> int:
    """An exclusive flock(2) on ``lock`` (created, holding our pid) → its descriptor; an
    OutputError naming the holder when another process has it. flock ends with the process,
    so a SIGKILLed holder leaves only a file, which the next run takes over."""
    import fcntl

    for _ in range(20):
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise OutputError(f"{shown}: cannot create its lock {lock} ({reason(exc)})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                pid = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            finally:
                os.close(fd)
            raise OutputError(
                f"{shown}: another aostudio run{f' (process {pid})' if pid.isdigit() else ''} "
                f"is writing it; wait for it to end, or choose {instead}"
            ) from None
        try:  # the holder before us may have removed the file: lock the one that is there
            if os.fstat(fd).st_ino == os.stat(lock).st_ino:
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
                return fd
        except OSError:
            pass
        os.close(fd)
    raise OutputError(f"{shown}: cannot take its lock {lock}")


def _drop_lock(fd: int, lock: Path) -> None:
    _unlink(lock)  # while still holding it (see _take_lock's inode test)
    os.close(fd)


@contextmanager
def exclusive(path: str | Path, what: str = "--out") -> Iterator[None]:
    """Hold the lock ``.NAME.aostudio-lock`` beside ``path`` for the block: a second run
    writing the same file(s) refuses in one line (tune's preset and the two files beside it)."""
    path = Path(os.path.abspath(path))
    created, p = [], path.parent
    while not p.exists():
        created.append(p)
        p = p.parent
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{what} {path}: cannot create {path.parent} ({reason(exc)})") from None
    lock = path.parent / f".{path.name}{LOCK_SUFFIX}"
    try:
        fd = _take_lock(lock, f"{what} {path}", "another name")
        try:
            yield
        finally:
            _drop_lock(fd, lock)
    finally:
        for d in created:  # deepest first; only if the run left them empty
            try:
                d.rmdir()
            except OSError:
                break


_open_folders: set[ResultsFolder] = set()
_redirects: list[tuple[str, Path]] = []  # (target folder, its staging folder) while writing


def _redirected(path: Path) -> Path:
    """A path inside a results folder being written goes to its staging folder instead."""
    if not _redirects:
        return path
    full = os.path.abspath(path)
    for target, staging in _redirects:
        if full.startswith(target + os.sep):
            return staging / os.path.relpath(full, target)
    return path


def abandon_all() -> None:
    """Give up every results folder this process left unfinished (the CLI calls it as a
    command ends, whatever the ending; an ``atexit`` hook is the last resort): their staging
    folders are removed, their locks released, the old runs stay as they were."""
    for folder in list(_open_folders):
        folder.abandon()


class ResultsFolder:
    """The ``--out DIR`` of a command that writes several files (compare, sweep, stability,
    errors, motion). DIR is the old run or the new one, file for file, never a mix.

    The pattern (app/commands/compare.py)::

        folder = ResultsFolder(args.out, "compare", OUTPUTS, force=args.force)
        folder.check()                      # before any work
        ...                                 # the work
        with folder.writing() as written:   # write every file under folder.path
            run_compare(..., folder.path, ...)
        folder.finish(written)              # swapped in; folder.path is args.out again

    - :meth:`check`: DIR writable (and its parent, where the new run is built); a lock
      (``.DIR.aostudio-lock`` beside it) so that a second run into DIR refuses in one line;
      what a killed run left beside DIR cleaned up; earlier results refused unless ``force``.
      ``outputs``: glob patterns of what the command writes, to recognise earlier results in
      a folder without a manifest (a run before manifests existed).
    - :meth:`writing`: the new run is built in the staging folder ``.DIR.aostudio-new.<pid>``
      beside DIR (so on the same file system), which is :attr:`path` until :meth:`finish`;
      a write through :func:`atomic_write` to a path under DIR inside the block lands there
      too. An exception, Ctrl-C or SIGTERM in the block removes the staging folder.
    - :meth:`finish`: writes the manifest ``.aostudio-results.json`` (every file of the new
      run), moves the files of DIR that are not the old run's (those its manifest does not
      list: a user's notes) into the new run, and swaps the new run in with one
      rename(2) exchange (two renames where the file system has no exchange; a run killed
      between them is put back by the next). The old run is then removed. Signals are held
      from the moment the swap begins; one that came before it keeps the old run.
    - Any ending before :meth:`finish` (an error, a signal, a return) leaves DIR as it was and
      nothing of the new run behind; a SIGKILLed run's staging folder is removed by the next
      run into DIR. :func:`abandon_all` does that for a process (the CLI calls it)."""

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
        self.listed: list[Path] = []  # those a manifest of ours lists: the old run's files
        self.previous_command: str | None = None
        # The folder the swap replaces: DIR, or the folder a symlink DIR points to.
        real = Path(os.path.abspath(self.folder))
        if self.folder.is_symlink() and self.folder.is_dir():
            real = Path(os.path.realpath(self.folder))
        self.target = real
        self.staging = real.parent / f".{real.name}{STAGING_TAG}{os.getpid()}"
        self.path = self.folder  # where to write: the staging folder inside writing()
        self._lock_fd: int | None = None
        self._created: list[Path] = []  # folders check() created to hold the lock
        self._existed = False
        self._pid = os.getpid()  # a forked child (a worker) never cleans up its parent's run

    # -- naming and what is ours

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

    def final(self, path: str | Path) -> Path:
        """Where a path written under :attr:`path` will be once the run is swapped in."""
        p = Path(path)
        try:
            return self.folder / p.relative_to(self.staging)
        except ValueError:
            return p

    # -- the lock

    def _lock(self) -> None:
        parent = self.target.parent
        missing = []
        p = parent
        while not p.exists():
            missing.append(p)
            p = p.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(
                f"{self.what} {self.folder}: cannot create {parent} ({reason(exc)})"
            ) from None
        self._created = missing
        lock = parent / f".{self.target.name}{LOCK_SUFFIX}"
        try:
            self._lock_fd, self._lock_path = _take_lock(lock, f"{self.what} {self.folder}"), lock
        except OutputError:
            self._remove_created()
            raise

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            _drop_lock(self._lock_fd, self._lock_path)
            self._lock_fd = None

    def _remove_created(self) -> None:
        for d in self._created:  # deepest first
            try:
                d.rmdir()
            except OSError:
                break
        self._created = []

    # -- what a killed run left

    def _leftovers(self, tag: str) -> list[Path]:
        pattern = f".{glob.escape(self.target.name)}{tag}*"
        return sorted(Path(p) for p in glob.glob(str(self.target.parent / pattern)))

    def _recover(self) -> None:
        """Under the lock: undo what a run killed mid-way (SIGKILL, power) left beside DIR."""
        olds = self._leftovers(OLD_TAG)
        if not self.target.exists() and olds:  # killed between the two renames of a swap
            os.rename(olds[-1], self.target)
            olds = olds[:-1]
        for left in [*self._leftovers(STAGING_TAG), *olds]:
            self._salvage(left)

    def _salvage(self, left: Path) -> None:
        """Remove a stale staging (or replaced) folder: our files go, anything else (a user's
        file caught mid-way through a swap) goes back into DIR."""
        if not left.is_dir() or left.is_symlink():
            return
        ours = _manifest_files(left)
        theirs_kept = []
        if ours is not None:
            ours |= _manifest_files(self.target) or set()
            ours.add(MANIFEST)
        for rel in _files(left):
            src = left / rel
            if ours is None or rel in ours:
                _unlink(src)
                continue
            dst = self.target / rel
            try:
                if dst.exists() or dst.is_symlink():
                    theirs_kept.append(rel)
                    continue
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.rename(src, dst)
            except OSError:
                theirs_kept.append(rel)
        _remove_empty_dirs(left, keep_root=False)
        if left.exists():
            print(
                f"aostudio: warning: {left} holds files an interrupted run could not put back "
                f"into {self.folder} ({', '.join(theirs_kept[:3]) or 'folders'}); look at them",
                file=sys.stderr,
            )
        else:
            print(
                f"notice: removed {left}, left by an aostudio run that was killed", file=sys.stderr
            )

    # -- the steps

    def check(self) -> None:
        """Before the work: a writable folder, the lock, and no earlier results in it unless
        ``force``."""
        check_folder(self.folder, self.what)
        if self.target.parent == self.target:
            raise OutputError(f"{self.what} {self.folder}: give a folder below the root")
        try:
            inside = Path.cwd().resolve().is_relative_to(self.target.resolve())
        except OSError:
            inside = False
        if inside:  # the swap would leave this shell in a folder that no longer exists
            raise OutputError(
                f"{self.what} {self.folder}: is the current folder (or holds it), and a new run "
                "replaces the folder whole; run from outside it, or give a folder below it"
            )
        if self.target.is_dir():
            try:
                mount = os.stat(self.target).st_dev != os.stat(self.target.parent).st_dev
            except OSError:
                mount = False
            if mount:
                raise OutputError(
                    f"{self.what} {self.folder}: is a mount point, and a new run is built beside "
                    "its folder and swapped in; give a folder inside it"
                )
            _probe(self.target.parent, self.target.name, self.what, self.folder, 0)
        self._existed = self.target.is_dir()
        self._lock()
        _open_folders.add(self)
        try:
            self._recover()
            self._existed = self._existed or self.target.is_dir()
            if not self._existed:
                return
            self.listed = self._listed()
            named = [
                Path(p) for pattern in self.outputs for p in glob.glob(str(self.folder / pattern))
            ]
            self.previous = self._inside([*self.listed, *named])
            if self.previous and not self.force:
                by = f"aostudio {self.previous_command}" if self.previous_command else "aostudio"
                names = [
                    str(p.relative_to(self.folder)) for p in self.previous if p.name != MANIFEST
                ]
                more = f" and {len(names) - 3} more" if len(names) > 3 else ""
                raise OutputError(
                    f"{self.what} {self.folder}: holds earlier results of {by} "
                    f"({', '.join(names[:3]) + more or MANIFEST}); pass --force to replace them,"
                    " or choose another folder"
                )
        except BaseException:
            self.abandon()
            raise

    @contextmanager
    def writing(self) -> Iterator[list[Path]]:
        """Build the new run in the staging folder (:attr:`path`); record what is written."""
        if self._lock_fd is None:
            raise RuntimeError("ResultsFolder.writing() before check()")
        try:
            if self.staging.exists():
                shutil.rmtree(self.staging)
            self.staging.mkdir()
        except OSError as exc:
            self.abandon()
            raise OutputError(
                f"{self.what} {self.folder}: cannot create {self.staging} ({reason(exc)})"
            ) from None
        self.path = self.staging
        entries = [(str(self.target), self.staging)]
        if os.path.abspath(self.folder) != str(self.target):
            entries.append((os.path.abspath(self.folder), self.staging))
        _redirects.extend(entries)
        try:
            with journal() as written:
                yield written
        except OutputError as exc:
            self.abandon()
            if exc.path is None or not Path(exc.path).is_relative_to(self.staging):
                raise
            raise OutputError(
                f"{self.what} {self.folder}: could not write "
                f"{Path(exc.path).relative_to(self.staging)} ({exc.why}); {self._kept()}",
                exc.why,
            ) from None
        except BaseException:
            self.abandon()
            raise
        finally:
            for entry in entries:
                if entry in _redirects:
                    _redirects.remove(entry)

    def finish(self, written: Iterable[str | Path] = ()) -> Path:
        """Swap the new run in (see the class); returns the manifest's path. ``written`` is
        accepted for callers that pass the journal: the manifest lists every file built."""
        from app.interrupts import deferred, raise_held

        del written  # everything in the staging folder is this run's
        if not self.staging.is_dir() or self._lock_fd is None:
            raise RuntimeError("ResultsFolder.finish() without check() and writing()")
        carried: list[tuple[Path, Path]] = []
        swapped = False
        try:
            with deferred():
                mine = [f for f in _files(self.staging) if f != MANIFEST]
                doc = {"tool": TOOL, "command": self.command, "files": mine}
                atomic_write_text(self.staging / MANIFEST, json.dumps(doc, indent=1) + "\n")
                raise_held()
                if self._existed and self.target.is_dir():
                    old = {str(p.relative_to(self.folder).as_posix()) for p in self.listed}
                    self._carry(Path("."), old | {MANIFEST}, set(mine), carried)
                raise_held()  # the last moment a Ctrl-C keeps the old run
                if not self.target.exists():
                    os.rename(self.staging, self.target)
                elif _exchange(self.staging, self.target):
                    pass  # the staging path now holds the old run
                else:
                    aside = self.target.parent / f".{self.target.name}{OLD_TAG}{os.getpid()}"
                    os.rename(self.target, aside)
                    os.rename(self.staging, self.target)
                    os.rename(aside, self.staging)
                swapped = True
                _fsync_dir(self.target.parent)
                try:
                    self._remove_tree(self.staging)
                except OSError:
                    pass  # what is left of the old run is removed by abandon() or the next run
        except BaseException as exc:
            if not swapped:
                for src, dst in reversed(carried):
                    try:
                        os.rename(dst, src)
                    except OSError:
                        pass
                self.abandon()
                if isinstance(exc, OSError) and not isinstance(exc, OutputError):
                    raise OutputError(
                        f"{self.what} {self.folder}: could not put the new run in place "
                        f"({reason(exc)}); {self._kept()}"
                    ) from None
                if isinstance(exc, OutputError) and exc.path == self.staging / MANIFEST:
                    raise OutputError(
                        f"{self.what} {self.folder}: could not write {MANIFEST} ({exc.why}); "
                        f"{self._kept()}",
                        exc.why,
                    ) from None
            else:
                self.abandon()
            raise
        self.abandon()  # the lock (nothing else is left)
        self.path = self.folder
        return self.folder / MANIFEST

    def _kept(self) -> str:
        return "the earlier results are unchanged" if self._existed else "nothing was written"

    def _carry(self, rel: Path, old: set[str], new: set[str], carried: list) -> None:
        """Move what is not the old run's from DIR/rel into the staging folder."""
        src_dir = self.target / rel
        for entry in sorted(os.scandir(src_dir), key=lambda e: e.name):
            r = (rel / entry.name).as_posix()
            if r in old or r in new:
                continue  # the old run's, or replaced by the new run's file of that name
            src, dst = src_dir / entry.name, self.staging / rel / entry.name
            is_dir = entry.is_dir(follow_symlinks=False)
            if is_dir and (dst.is_dir() or any(o.startswith(r + "/") for o in old)):
                if not dst.exists():
                    dst.mkdir()
                self._carry(rel / entry.name, old, new, carried)
                continue
            if dst.exists() or dst.is_symlink():
                continue
            os.rename(src, dst)
            carried.append((src, dst))

    @staticmethod
    def _remove_tree(root: Path) -> None:
        """Remove a replaced run, its manifest last (so that a run killed mid-way leaves a
        folder whose manifest still says which files are ours)."""
        for rel in _files(root):
            if rel != MANIFEST:
                _unlink(root / rel)
        _unlink(root / MANIFEST)
        _remove_empty_dirs(root, keep_root=False)

    def abandon(self) -> None:
        """Remove the staging folder and release the lock; DIR stays as it was."""
        from app.interrupts import deferred

        if os.getpid() != self._pid:
            return
        with deferred():
            if self.staging.exists() and self.staging.is_dir():
                shutil.rmtree(self.staging, ignore_errors=True)
            if not self._existed and self.target.is_dir() and not any(self.target.iterdir()):
                try:  # an empty folder a command made for its outputs before failing
                    self.target.rmdir()
                except OSError:
                    pass
            self._unlock()
            self._remove_created()
            _open_folders.discard(self)
            self.path = self.folder


atexit.register(abandon_all)
