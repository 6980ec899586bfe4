"""Independent tasks run side by side in forked worker processes, or one after another.

pidsynth's long steps are CPU-bound Python and native code (matplotlib, IPOPT) that threads do not
run in parallel. Where the operating system can fork (Linux), :func:`forked_map` runs each task in a
child process that inherits everything the parent has built (compiled functions, solvers, figures'
data), so nothing is pickled on the way in and only the result comes back. Elsewhere, in a process
that already runs other Python threads, in a daemonic process (a pool's worker: the pool already
uses the cores) and with one worker, the tasks run in order in the calling process. Both ways give
the same results.

The number of workers is the number of CPUs this process may use, at most four; the environment
variable ``PIDSYNTH_WORKERS`` overrides it (``1``: never fork).
"""

from __future__ import annotations

import contextlib
import gc
import multiprocessing
import os
import pickle
import select
import signal
import struct
import sys
import threading
import warnings
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from pidsynth.errors import SpecError

__all__ = ["WORKERS_VARIABLE", "forked_map", "worker_count"]

T = TypeVar("T")

#: the environment variable that sets the number of worker processes (1: run everything in order)
WORKERS_VARIABLE = "PIDSYNTH_WORKERS"
_MAX_DEFAULT = 4
_CHUNK = 1 << 20
_NUMBER = struct.Struct("<I")  # a task's number in the workers' queue
_HEADER = struct.Struct("<IQ")  # a result's task number and length
_in_worker = False  # set in a worker: its tasks do not fork again


def worker_count() -> int:
    """How many tasks :func:`forked_map` runs at once here (1: in order, in this process).

    Raises
    ------
    SpecError
        ``PIDSYNTH_WORKERS`` is set but is not a positive integer.
    """
    text = os.environ.get(WORKERS_VARIABLE, "").strip()
    if text:
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            raise SpecError(
                f"the environment variable {WORKERS_VARIABLE} must be a positive integer (1: no worker processes), "
                f"found {text!r}"
            )
        requested = value
    else:
        try:
            requested = min(len(os.sched_getaffinity(0)), _MAX_DEFAULT)
        except AttributeError:  # (not on every platform)
            requested = min(os.cpu_count() or 1, _MAX_DEFAULT)
    return requested if _can_fork() else 1


def _can_fork() -> bool:
    """Whether forking is safe here: Linux, the main thread, no other Python thread, not a pool's worker."""
    return (
        not _in_worker
        and sys.platform.startswith("linux")
        and hasattr(os, "fork")
        and threading.current_thread() is threading.main_thread()
        and threading.active_count() == 1
        and not multiprocessing.current_process().daemon
    )


def forked_map(
    tasks: Sequence[Callable[[], T]], *, workers: int | None = None, meanwhile: Callable[[], object] | None = None
) -> list[T]:
    """The result of every task, in order, at most ``workers`` of them running at once.

    Parameters
    ----------
    tasks
        Callables without arguments. Each one's result must pickle (it crosses a pipe). A task must not
        rely on side effects in the calling process: in a worker they are lost.
    workers
        At most this many tasks at once; None: :func:`worker_count`. With 1, one task, or where forking
        is not safe, the tasks run in order in this process.
    meanwhile
        Something to do in this process while the workers run (its value is dropped; without workers it
        runs first).

    Returns
    -------
    list
        ``tasks[i]()`` at position ``i``.

    Notes
    -----
    A task that raises in a worker, or whose worker ends without a result (killed, or a result that
    does not pickle), is run again in this process, where it raises (or returns) as it would have
    without workers.
    """
    count = worker_count() if workers is None else min(max(int(workers), 1), worker_count())
    if count <= 1 or len(tasks) <= 1:
        if meanwhile is not None:
            meanwhile()
        return [task() for task in tasks]
    results: dict[int, T] = {}
    count = min(count, len(tasks))
    sys.stdout.flush()
    sys.stderr.flush()
    # the workers take task numbers from one pipe, so a worker that finishes early takes the next task
    # and each is set up (forked) only once
    numbers_out, numbers_in = os.pipe()
    os.write(numbers_in, b"".join(_NUMBER.pack(i) for i in range(len(tasks))))
    os.close(numbers_in)
    running: dict[int, tuple[int, bytearray]] = {}  # a worker's result pipe -> (its pid, data so far)
    # a collection in a worker would touch every object it inherited, and so copy the whole heap page
    # by page: the objects that exist now are left out of the workers' collections
    gc.freeze()
    try:
        for _ in range(count):
            read_end, write_end = os.pipe()
            pid = _fork()
            if pid == 0:  # the worker: never returns
                for fd in (read_end, *running):  # (an earlier worker's pipe must close when the caller closes it)
                    os.close(fd)
                _work(tasks, numbers_out, write_end)
            os.close(write_end)
            running[read_end] = (pid, bytearray())
        os.close(numbers_out)
        numbers_out = -1
        if meanwhile is not None:
            meanwhile()
        while running:
            ready, _, _ = select.select(list(running), [], [])
            for fd in ready:
                chunk = os.read(fd, _CHUNK)
                if chunk:
                    running[fd][1].extend(chunk)
                    continue
                pid, data = running.pop(fd)
                os.close(fd)
                os.waitpid(pid, 0)
                results.update(_received(data))
    finally:
        gc.unfreeze()
        if numbers_out >= 0:
            os.close(numbers_out)
        for fd, (pid, _) in running.items():  # interrupted: no worker outlives the call
            os.close(fd)
            try:
                os.kill(pid, signal.SIGKILL)  # (a worker holds nothing worth saving)
                os.waitpid(pid, 0)
            except OSError:
                pass
    # a task that failed in its worker, or whose worker died, runs here
    for index in range(len(tasks)):
        if index not in results:
            results[index] = tasks[index]()
    return [results[i] for i in range(len(tasks))]


def _received(data: bytearray) -> dict[int, Any]:
    """The results a worker sent (number, length, pickle; a length of 0: the task failed there)."""
    out: dict[int, Any] = {}
    at = 0
    while at + _HEADER.size <= len(data):
        index, size = _HEADER.unpack_from(data, at)
        at += _HEADER.size
        if at + size > len(data):
            break  # the worker died while sending
        if size:
            with contextlib.suppress(Exception):  # (a result that does not unpickle here: the task runs again)
                out[index] = pickle.loads(data[at : at + size])
        at += size
    return out


def _fork() -> int:
    with warnings.catch_warnings():
        # (Python 3.12 warns whenever native threads exist: BLAS's idle pool is safe to fork, it has fork handlers)
        warnings.filterwarnings("ignore", message=".*use of fork", category=DeprecationWarning)
        return os.fork()


def _work(tasks: Sequence[Callable[[], object]], numbers: int, write_end: int) -> None:
    """The worker's side: run the tasks whose numbers it reads, send each result; never returns."""
    global _in_worker
    _in_worker = True
    try:
        # an interrupt or a termination ends a worker at once (the caller's handlers are for the caller)
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        while len(raw := os.read(numbers, _NUMBER.size)) == _NUMBER.size:
            (index,) = _NUMBER.unpack(raw)
            try:
                payload = pickle.dumps(tasks[index](), protocol=pickle.HIGHEST_PROTOCOL)
            except BaseException:
                payload = b""
            view = memoryview(_HEADER.pack(index, len(payload)) + payload)
            while view:
                view = view[os.write(write_end, view) :]
    finally:
        os._exit(0)
