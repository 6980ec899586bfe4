"""Independent tasks run side by side in forked worker processes, or one after another.

pidsynth's long steps are CPU-bound Python and native code (matplotlib, IPOPT) that threads do not
run in parallel. Where the operating system can fork (Linux), :func:`forked_map` runs the tasks in
child processes that inherit everything the parent has built (compiled functions, solvers, figures'
data), so nothing is pickled on the way in and only the results come back. Elsewhere, in a process
that runs other Python threads (forking copies the locks they hold), inside a worker and with one
worker, the tasks run in order in the calling process. Either way the results are equal; objects
the caller names as ``shared`` come back as the caller's own objects, not copies.

The number of workers is the number of CPUs this process may use, at most four; the environment
variable ``PIDSYNTH_WORKERS`` overrides it (``1``: never fork). A process pool that runs pidsynth in
its workers should set it to 1 there (:mod:`pidsynth.sweep` does): the pool already uses the cores.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import io
import multiprocessing
import os
import pickle
import selectors
import signal
import struct
import sys
import threading
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from pidsynth.errors import SpecError

if sys.platform != "win32":
    import fcntl

__all__ = ["WORKERS_VARIABLE", "forked_map", "hold_during_forks", "in_worker", "thread_count", "worker_count"]

T = TypeVar("T")

#: the environment variable that sets the number of worker processes (1: run everything in order)
WORKERS_VARIABLE = "PIDSYNTH_WORKERS"
_MAX_DEFAULT = 4
_CHUNK = 1 << 20
_PIPE_SIZE = 1 << 20  # (results of up to a megabyte wait in the pipe while the caller works meanwhile)
_NUMBER = struct.Struct("<I")  # a task's number in the workers' queue
_HEADER = struct.Struct("<IQ")  # a result's task number and length
_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_in_worker = False  # set in a worker: its tasks do not fork again
_running = False  # a forked_map is running in this process: a nested one (e.g. from meanwhile) runs in order
_holds: list[tuple[Callable[[], None], Callable[[], None]]] = []


def hold_during_forks(pause: Callable[[], None], resume: Callable[[], None]) -> Callable[[], None]:
    """Have :func:`forked_map` pause a thread of the caller's while it forks; the function that undoes this.

    A process with another Python thread does not fork (the thread may hold a lock the workers would
    inherit held). An owner that can stop its thread (a progress display's ticker) registers here:
    ``pause`` must return once the thread has ended, ``resume`` starts it again; :func:`forked_map`
    calls them before it decides whether to fork and once its workers are forked.
    """
    entry = (pause, resume)
    _holds.append(entry)

    def release() -> None:
        with contextlib.suppress(ValueError):
            _holds.remove(entry)

    return release


@contextlib.contextmanager
def _held() -> Iterator[Callable[[], None]]:
    """The registered threads paused; the function that resumes them (called at the latest on leaving)."""
    paused: list[Callable[[], None]] = []
    state = {"resumed": False}

    def resume() -> None:
        if not state["resumed"]:
            state["resumed"] = True
            for start in reversed(paused):
                start()

    try:
        for pause, start in list(_holds):
            pause()
            paused.append(start)
        yield resume
    finally:
        resume()


def worker_count() -> int:
    """How many tasks :func:`forked_map` runs at once here (1: in order, in this process).

    Raises
    ------
    SpecError
        ``PIDSYNTH_WORKERS`` is set but is not a positive integer.
    """
    requested = _requested()
    return requested if _can_fork() else 1


def in_worker() -> bool:
    """Whether this code runs in a worker process of :func:`forked_map` (a task run beside others).

    A task may do more there than it would in order in the caller (work whose result may be dropped
    costs nothing but a core that would otherwise be idle).
    """
    return _in_worker


def thread_count() -> int:
    """How many threads native code may use here: as many as worker processes would run.

    ``PIDSYNTH_WORKERS`` (or the CPUs the process may use, at most four); 1 inside a worker, or while
    this process's workers run. Other Python threads do not count (threads are not forked).

    Raises
    ------
    SpecError
        ``PIDSYNTH_WORKERS`` is set but is not a positive integer.
    """
    requested = _requested()
    return 1 if _in_worker or _running else requested


def _requested() -> int:
    """``PIDSYNTH_WORKERS``, or the CPUs the process may use (at most ``_MAX_DEFAULT``)."""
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
    return requested


def _can_fork() -> bool:
    """Whether forking is safe here: Linux, the main thread, no other Python thread, not a worker."""
    return (
        not _in_worker
        and not _running
        and sys.platform.startswith("linux")
        and hasattr(os, "fork")
        and threading.current_thread() is threading.main_thread()
        and threading.active_count() == 1
        and not multiprocessing.current_process().daemon
    )


def forked_map(
    tasks: Sequence[Callable[[], T]],
    *,
    workers: int | None = None,
    meanwhile: Callable[[], object] | None = None,
    shared: Sequence[object] = (),
    idle: Callable[[], object] | None = None,
    on_result: Callable[[int, T], object] | None = None,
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
    shared
        Objects of the caller that results may refer to (e.g. the problem): a result refers to the
        caller's object itself, as it would without workers, instead of a copy.
    idle
        Something more to do in this process that only uses spare time: while the workers run, after
        ``meanwhile``; without workers, after the tasks (so that it delays none of them). Its value
        is dropped.
    on_result
        Called in this process with each task's index and result as soon as it is here (e.g. for a
        progress line): in the order the workers finish them (once ``meanwhile`` and ``idle`` are
        done), or in order without workers. Once per task. Should it raise, the workers are killed and
        the exception reaches the caller (the results that had arrived are lost).

    Returns
    -------
    list
        ``tasks[i]()`` at position ``i``.

    Notes
    -----
    A task that raises in a worker, or whose worker ends without a result (killed, or a result that
    does not pickle), is run again in this process, where it raises (or returns) as it would have
    without workers. No worker outlives the call: an interrupted caller kills them, and a worker whose
    caller died is killed by the system.
    """
    if len(tasks) <= 1 or _running or _in_worker:
        return _in_order(tasks, meanwhile, idle, on_result)
    with _held() as resume:
        return _forked_map(tasks, workers, meanwhile, shared, resume, idle, on_result)


def _in_order(
    tasks: Sequence[Callable[[], T]],
    meanwhile: Callable[[], object] | None,
    idle: Callable[[], object] | None,
    on_result: Callable[[int, T], object] | None,
) -> list[T]:
    """:func:`forked_map` without workers: ``meanwhile``, the tasks, then ``idle``."""
    if meanwhile is not None:
        meanwhile()
    results = []
    for index, task in enumerate(tasks):
        results.append(task())
        if on_result is not None:
            on_result(index, results[-1])
    if idle is not None:
        idle()
    return results


def _forked_map(
    tasks: Sequence[Callable[[], T]],
    workers: int | None,
    meanwhile: Callable[[], object] | None,
    shared: Sequence[object],
    resume: Callable[[], None],
    idle: Callable[[], object] | None,
    on_result: Callable[[int, T], object] | None,
) -> list[T]:
    global _running
    count = worker_count() if workers is None else min(max(int(workers), 1), worker_count())
    numbers_out = numbers_in = -1
    if count > 1 and len(tasks) > 1:
        # the workers take task numbers from one pipe, so a worker that finishes early takes the next task
        # and each is set up (forked) only once; every number must fit in the pipe at once
        numbers_out, numbers_in = os.pipe()
        if _NUMBER.size * len(tasks) > _grow(numbers_in):
            os.close(numbers_out)
            os.close(numbers_in)
            count = 1
    if count <= 1 or len(tasks) <= 1:
        resume()
        return _in_order(tasks, meanwhile, idle, on_result)
    results: dict[int, T] = {}
    sys.stdout.flush()
    sys.stderr.flush()
    _running = True
    running: dict[int, int] = {}  # a worker's result pipe -> its pid
    received: dict[int, bytearray] = {}
    selector = selectors.DefaultSelector()
    frozen = gc.get_freeze_count() == 0  # (a host that froze objects itself keeps them frozen)
    try:
        os.write(numbers_in, b"".join(_NUMBER.pack(i) for i in range(len(tasks))))
        os.close(numbers_in)
        numbers_in = -1
        if frozen:
            # a collection in a worker would touch every object it inherited, and so copy the whole
            # heap page by page: the objects that exist now are left out of the workers' collections
            gc.freeze()
        for _ in range(min(count, len(tasks))):
            if not _start_worker(tasks, shared, numbers_out, running):
                break  # (no more processes to be had: the ones started do the work)
        for fd in running:
            received[fd] = bytearray()
            selector.register(fd, selectors.EVENT_READ)
        os.close(numbers_out)
        numbers_out = -1
        resume()  # (the workers exist: the caller's threads may run again)
        if meanwhile is not None:
            meanwhile()
        if idle is not None:
            idle()
        while running:
            for key, _ in selector.select():
                fd = int(key.fd)
                chunk = os.read(fd, _CHUNK)
                if chunk:
                    received[fd].extend(chunk)
                    arrived, used = _received(received[fd], shared)
                    del received[fd][:used]  # (only an incomplete result stays)
                    results.update(arrived)
                    if on_result is not None:
                        for index, value in arrived.items():
                            on_result(index, value)
                    continue
                selector.unregister(fd)
                os.close(fd)
                _reap(running.pop(fd))
                del received[fd]
    finally:
        _running = False
        if frozen:
            gc.unfreeze()
        selector.close()
        for fd in (numbers_in, numbers_out):
            if fd >= 0:
                os.close(fd)
        for fd, pid in running.items():  # interrupted: no worker outlives the call
            os.close(fd)
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)  # (a worker holds nothing worth saving)
            _reap(pid)
    # a task that failed in its worker, or whose worker died, runs here
    for index in range(len(tasks)):
        if index not in results:
            results[index] = tasks[index]()
            if on_result is not None:
                on_result(index, results[index])
    return [results[i] for i in range(len(tasks))]


def _start_worker(
    tasks: Sequence[Callable[[], object]], shared: Sequence[object], numbers: int, running: dict[int, int]
) -> bool:
    """Fork one worker (registered in ``running`` before any signal is let through); False if none can be."""
    try:
        read_end, write_end = os.pipe()
    except OSError:
        return False
    with _signals_blocked():
        try:
            pid = _fork()
        except OSError:
            os.close(read_end)
            os.close(write_end)
            return False
        if pid == 0:  # the worker: never returns
            try:
                for fd in (read_end, *running):  # (an earlier worker's pipe must close when the caller closes it)
                    os.close(fd)
                # an interrupt or a termination ends a worker at once (the caller's handlers are the caller's)
                for signum in _SIGNALS:
                    signal.signal(signum, signal.SIG_DFL)
                signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)
                _die_with_parent()
            except BaseException:
                os._exit(1)
            _work(tasks, shared, numbers, write_end)
        os.close(write_end)
        running[read_end] = pid
    return True


@contextlib.contextmanager
def _signals_blocked() -> Iterator[None]:
    """SIGINT and SIGTERM held back (and then delivered), so a fork and its bookkeeping are not split."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _fork() -> int:
    with warnings.catch_warnings():
        # (Python 3.12 warns whenever native threads exist: BLAS's idle pool is safe to fork, it has fork handlers)
        warnings.filterwarnings("ignore", message=".*use of fork", category=DeprecationWarning)
        return os.fork()


def _grow(fd: int) -> int:
    """Let the pipe hold a megabyte (Linux), so a worker's results wait there while the caller is busy; its size."""
    if sys.platform == "win32":
        return 0
    with contextlib.suppress(OSError, AttributeError):
        fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, _PIPE_SIZE)
    try:
        return int(fcntl.fcntl(fd, fcntl.F_GETPIPE_SZ))
    except (OSError, AttributeError):
        return 1 << 16  # (a pipe holds 64 KiB unless told otherwise)


def _die_with_parent() -> None:
    """Ask Linux to kill this worker when its caller dies (a caller killed outright runs no clean-up)."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    if os.getppid() == 1:  # (the caller died before that took effect)
        os._exit(1)


def _reap(pid: int) -> None:
    with contextlib.suppress(ChildProcessError):  # (a host that ignores SIGCHLD has no children to wait for)
        os.waitpid(pid, 0)


def _received(data: bytearray, shared: Sequence[object]) -> tuple[dict[int, Any], int]:
    """The complete results in what a worker sent so far, and how many bytes they take.

    Each is its task's number, its length and its pickle (a length of 0: the task failed there); an
    incomplete one at the end is still on its way, or was cut short by the worker's death.
    """
    out: dict[int, Any] = {}
    at = 0
    with memoryview(data) as view:  # (released before the caller trims ``data``)
        while at + _HEADER.size <= len(view):
            index, size = _HEADER.unpack_from(view, at)
            if at + _HEADER.size + size > len(view):
                break  # (the rest of it is still on its way)
            at += _HEADER.size
            if size:
                with contextlib.suppress(Exception):  # (a result that does not unpickle here: the task runs again)
                    unpickler = pickle.Unpickler(io.BytesIO(view[at : at + size]))
                    unpickler.persistent_load = shared.__getitem__  # type: ignore[method-assign]
                    out[index] = unpickler.load()
            at += size
    return out, at


def _work(tasks: Sequence[Callable[[], object]], shared: Sequence[object], numbers: int, write_end: int) -> None:
    """The worker's side: run the tasks whose numbers it reads, send each result; never returns."""
    global _in_worker
    _in_worker = True
    by_id = {id(obj): k for k, obj in enumerate(shared)}
    try:
        _grow(write_end)
        while len(raw := os.read(numbers, _NUMBER.size)) == _NUMBER.size:
            (index,) = _NUMBER.unpack(raw)
            try:
                buffer = io.BytesIO()
                pickler = pickle.Pickler(buffer, protocol=pickle.HIGHEST_PROTOCOL)
                pickler.persistent_id = lambda obj: by_id.get(id(obj))  # type: ignore[method-assign]
                pickler.dump(tasks[index]())
                payload = buffer.getvalue()
            except BaseException:
                payload = b""
            view = memoryview(_HEADER.pack(index, len(payload)) + payload)
            while view:
                view = view[os.write(write_end, view) :]
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(0)
