"""Running one reader call in a forked child process, its result (or its error) sent back pickled.

Two uses:

- isolation: a native parser (ufbx) that may crash on a hostile file crashes the child, and the
  caller turns that into a :class:`~toolkit.errors.ReadError` (``toolkit.io.fbx``);
- overlap: the caller does other work while the child reads, on the other core; the CLI's
  ``convert`` loads OpenUSD (0.17-0.2 s) while a Poser figure or a glTF file is being parsed
  (:func:`toolkit.io.read_while_loading`), and the Poser reader parses a large figure's statements
  while a child reads its OBJ and morph deltas (``toolkit.io.poser``).

What the child logs, and what it records in the :mod:`toolkit.safety` session (files read,
references left out), is handed back and replayed in the caller, in order, through the caller's
own loggers and session: the child never writes to the caller's log handlers or streams.
"""
from __future__ import annotations

import gc
import io
import logging
import os
import pickle
import signal
import sys
import threading
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .. import safety
from ..errors import ToolkitError

#: Set to "1" to run every reader in the calling process (no fork for overlap or isolation).
IN_PROCESS_ENV = "TOOLKIT_READ_IN_PROCESS"

_IN_CHILD = False


@dataclass(frozen=True)
class ChildDied:
    """The child ended without sending a result: a signal, an exit status, or a result that could not be pickled."""

    cause: str


def in_child() -> bool:
    """Whether this process is such a child (a reader that would fork for isolation can run in place)."""
    return _IN_CHILD


def can_fork() -> bool:
    """Whether a child may be forked here: Linux, not disabled, and no other Python thread running.

    Forking a process that runs other threads can leave locks they hold locked forever in the child.
    A child forks no child of its own: both cores are busy already.
    """
    return (sys.platform.startswith("linux") and hasattr(os, "fork") and os.environ.get(IN_PROCESS_ENV) != "1"
            and threading.active_count() == 1 and not _IN_CHILD)


class _Collector(logging.Handler):
    """Keeps the child's log records, made picklable (message formatted, no arguments or traceback objects)."""

    def __init__(self) -> None:
        super().__init__(logging.NOTSET)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        record.msg = record.getMessage()
        record.args = None
        if record.exc_info:
            record.exc_text = logging.Formatter().formatException(record.exc_info)
            record.exc_info = None
        self.records.append(record)


def _read_only_array(data: bytes, dtype: str, shape: tuple[int, ...]) -> np.ndarray:
    return np.frombuffer(data, dtype=dtype).reshape(shape)   # read-only: a view of the unpickled bytes


class _Pickler(pickle.Pickler):
    """Pickles read-only arrays as read-only (numpy's own pickling makes every array writable again)."""

    def reducer_override(self, obj: Any) -> Any:
        if type(obj) is np.ndarray and not obj.flags.writeable and not obj.dtype.hasobject:
            return _read_only_array, (obj.tobytes(), obj.dtype.str, obj.shape)
        return NotImplemented


def _dumps(value: Any) -> bytes:
    buffer = io.BytesIO()
    _Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(value)
    return buffer.getvalue()


def _collect_logs() -> _Collector:
    """In the child: every record goes to one collector at the root, none to the inherited handlers."""
    collector = _Collector()
    manager = logging.root.manager
    for logger in [logging.root, *manager.loggerDict.values()]:
        if isinstance(logger, logging.Logger):
            logger.handlers = []
            if logger is not logging.root:
                logger.propagate = True
    logging.root.addHandler(collector)
    return collector


def run(function: Callable[..., Any], *args: Any, beside: Callable[[], None] | None = None,
        disable_gc: bool = False) -> Any:
    """``function(*args)`` in a forked child; its return value here, or its ToolkitError raised here.

    Parameters
    ----------
    function
        Called in the child. Its return value must pickle.
    beside
        Called here while the child works.
    disable_gc
        Keep the cyclic collector off in the child (bindings whose objects it must never walk).

    Returns
    -------
    The child's return value (its read-only arrays still read-only), or a :class:`ChildDied` when the
    child ended without a result (killed by a signal, an exception other than a :class:`ToolkitError`,
    a result that cannot be pickled).
    """
    with start(function, *args, disable_gc=disable_gc) as child:
        if beside is not None:
            beside()
        return child.result()


class Running:
    """A child started by :func:`start`: take its :meth:`result`, or :meth:`cancel` it.

    Used as a context manager, a child whose result was not taken is cancelled on the way out (the
    caller raised, or decided it does not need the child's work).
    """

    def __init__(self, pid: int, read_end: int) -> None:
        self._pid = pid
        self._read_end: int | None = read_end

    def result(self) -> Any:
        """The child's return value, its ToolkitError raised here, or a :class:`ChildDied`.

        The child's log records and :mod:`toolkit.safety` records are replayed here first.
        """
        if self._read_end is None:
            raise RuntimeError("the child's result was already taken, or it was cancelled")
        read_end, self._read_end = self._read_end, None
        try:
            data = _receive(read_end)
            _, status = os.waitpid(self._pid, 0)
        except BaseException:
            self._kill()   # the caller was interrupted: the child's work is not wanted any more
            raise
        if data is None:
            return ChildDied(f"signal {os.WTERMSIG(status)}" if os.WIFSIGNALED(status)
                             else f"exit status {os.WEXITSTATUS(status)}")
        try:
            kind, value, records, files_read, outside = pickle.loads(data)
        except Exception as exc:  # noqa: BLE001 - a message that does not unpickle
            return ChildDied(f"an unreadable result ({type(exc).__name__})")
        del data
        session = safety.current()
        if session is not None:
            session.read.update(files_read)
            session.outside.extend(outside)
        for record in records:
            logger = logging.getLogger(record.name)
            if logger.isEnabledFor(record.levelno):
                logger.handle(record)
        if kind == "error":
            raise value
        if kind == "died":
            return ChildDied(value)
        return value

    def cancel(self) -> None:
        """Stop the child and drop whatever it did: no result, no log records, no safety records."""
        if self._read_end is None:
            return
        os.close(self._read_end)
        self._read_end = None
        self._kill()

    def _kill(self) -> None:
        try:
            os.kill(self._pid, signal.SIGKILL)
            os.waitpid(self._pid, 0)
        except OSError:
            pass

    def __enter__(self) -> "Running":
        return self

    def __exit__(self, *exc: object) -> None:
        self.cancel()


def start(function: Callable[..., Any], *args: Any, disable_gc: bool = False) -> Running:
    """Fork a child that calls ``function(*args)``; the caller goes on and later takes :meth:`Running.result`.

    The child's ``safety`` records count from this call: what the session held before is the caller's.
    """
    session = safety.current()
    outside_before = len(session.outside) if session is not None else 0
    sys.stdout.flush()
    sys.stderr.flush()
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - runs in the child, which never returns
        _child_main(function, args, read_end, write_end, disable_gc, outside_before)
    os.close(write_end)
    return Running(pid, read_end)


def _receive(read_end: int) -> bytearray | None:
    """The child's whole message (its length first, 8 bytes), or None when it ended without one."""
    with os.fdopen(read_end, "rb") as pipe:
        header = pipe.read(8)
        if len(header) < 8:
            return None
        data = bytearray(int.from_bytes(header, "little"))
        view = memoryview(data)
        while view:
            got = pipe.readinto(view)
            if not got:
                return None   # cut short: the child died while sending
            view = view[got:]
    return data


def _child_main(function: Callable[..., Any], args: tuple, read_end: int, write_end: int, disable_gc: bool,
                outside_before: int) -> None:  # pragma: no cover - runs in the child
    global _IN_CHILD
    status = 0
    try:
        os.close(read_end)
        _IN_CHILD = True
        gc.freeze()   # the child's collections then leave the inherited objects (and their pages) alone
        if disable_gc:
            gc.disable()
        collector = _collect_logs()
        message: tuple
        try:
            message = ("ok", function(*args))
        except ToolkitError as exc:
            message = ("error", exc)
        except BaseException as exc:  # noqa: BLE001 - the caller decides (read again in place, or refuse)
            message = ("died", f"{type(exc).__name__}: {exc}")
        session = safety.current()
        files_read = set(session.read) if session is not None else set()
        outside = list(session.outside[outside_before:]) if session is not None else []
        try:
            data = _dumps((*message, collector.records, files_read, outside))
        except Exception as exc:  # noqa: BLE001 - e.g. a result holding an object that does not pickle
            data = pickle.dumps(("died", f"the result does not pickle ({type(exc).__name__}: {exc})",
                                 collector.records, files_read, outside), protocol=pickle.HIGHEST_PROTOCOL)
        for part in (len(data).to_bytes(8, "little"), data):
            view = memoryview(part)
            while view:
                view = view[os.write(write_end, view):]
    except BaseException:  # noqa: BLE001
        status = 1
    finally:
        os._exit(status)  # no finalizers, no atexit handlers, no flushing the parent's buffers
