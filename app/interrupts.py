"""Ctrl-C and SIGTERM: every command ends with one line and its outputs as they were.

- Inside :func:`handlers` (the CLI, app/cli.py) SIGINT raises :class:`KeyboardInterrupt` and
  SIGTERM raises :class:`Terminated`. Both derive from ``BaseException`` only, so ``except
  Exception`` does not swallow them and the atomic writer's cleanup (app/fileio.py) removes
  its temporary file. The CLI turns them into exit status 130 and 143.
- An interrupt that lands inside an import is held until the outermost import returns, then
  raised: C extensions turn it into an ImportError or drop it (numpy's import of datetime
  does), and trimesh catches ``BaseException`` around its optional imports, so raised there
  it would be lost, or the command would fail with a misleading error.
- :func:`shielded` runs library code that catches ``BaseException`` (trimesh's loaders): the
  interrupt still stops it at once, and if the code swallowed it, it is raised again when the
  code returns.
"""

from __future__ import annotations

import builtins
import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["Terminated", "deferred", "handlers", "raise_held", "shielded"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(BaseException):  # noqa: N818 (named for what happened, like KeyboardInterrupt)
    """SIGTERM arrived. Like KeyboardInterrupt it is no ``Exception``."""


def _kind(signum: int) -> type[BaseException]:
    return KeyboardInterrupt if signum == signal.SIGINT else Terminated


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


class _State:
    active = False  # handlers() is installed
    depth = 0  # imports (and deferred() blocks) running on the main thread
    pending: int | None = None  # the signal held until they end


_state = _State()
_original_import = builtins.__import__


def _release() -> None:
    if _state.depth == 0 and _state.pending is not None:
        signum, _state.pending = _state.pending, None
        raise _kind(signum)(f"signal {signum}")


def _on_signal(signum, frame) -> None:
    if _state.depth > 0:
        if _state.pending is None:
            _state.pending = signum
        return
    raise _kind(signum)(f"signal {signum}")


def _import(*args, **kwargs):
    if not (_state.active and _main_thread()):
        return _original_import(*args, **kwargs)
    _state.depth += 1
    try:
        return _original_import(*args, **kwargs)
    finally:
        _state.depth -= 1
        _release()


def raise_held() -> None:
    """Inside :func:`deferred`: raise a signal that arrived during the block now, before a
    step that must not follow it (a results folder's swap: Ctrl-C before it keeps the old run)."""
    if _state.active and _main_thread() and _state.pending is not None:
        signum, _state.pending = _state.pending, None
        raise _kind(signum)(f"signal {signum}")


@contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM during the block (an import that must not be cut short) and
    raise them after it. Outside :func:`handlers`, :func:`shielded` without ``prompt``."""
    if not _main_thread():
        yield
        return
    if not _state.active:
        with shielded(prompt=False):
            yield
        return
    _state.depth += 1
    try:
        yield
    finally:
        _state.depth -= 1
        _release()


@contextmanager
def handlers() -> Iterator[None]:
    """SIGINT → KeyboardInterrupt (whatever a library set before), SIGTERM → Terminated, both
    held while an import runs, for the duration of the block; the previous handlers are
    restored after it."""
    if not _main_thread() or _state.active:
        yield
        return
    saved = {s: signal.getsignal(s) for s in SIGNALS}
    for s in SIGNALS:
        signal.signal(s, _on_signal)
    _state.active, _state.depth, _state.pending = True, 0, None
    builtins.__import__ = _import
    try:
        yield
    finally:
        builtins.__import__ = _original_import
        _state.active, _state.depth, _state.pending = False, 0, None
        for s, h in saved.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


@contextmanager
def shielded(prompt: bool = True) -> Iterator[None]:
    """Run code that may catch ``BaseException`` (and so a Ctrl-C) without losing a Ctrl-C
    or a SIGTERM.

    A signal during the block is recorded; with ``prompt`` it is also raised at once, so a
    long load stops (``prompt=False`` lets the code finish first). If the code swallowed it,
    or turned it into another error, it is raised again when the block ends, through the
    handler that was there before."""
    if not _main_thread():
        yield
        return
    before = {s: signal.getsignal(s) for s in SIGNALS}
    hits: list[int] = []

    def record(signum, frame) -> None:
        hits.append(signum)
        if prompt:
            raise _kind(signum)(f"signal {signum}")

    for s in SIGNALS:
        signal.signal(s, record)
    failure: BaseException | None = None
    try:
        yield
    except (KeyboardInterrupt, Terminated):
        raise  # it got through: nothing to raise again
    except BaseException as exc:
        if not hits:
            raise
        failure = exc  # most likely a consequence of the swallowed signal
    finally:
        for s, h in before.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
    if hits:
        signum = hits[0]
        handler = before[signum]
        if callable(handler):
            handler(signum, None)
        elif handler == signal.SIG_DFL:
            os.kill(os.getpid(), signum)
    if failure is not None:
        raise failure
