"""Tasks side by side in forked workers: same results as in order, failures fall back, bad settings named."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

from pidsynth.errors import SpecError
from pidsynth.reports.figures import FigureQueue, draw_now
from pidsynth.workers import WORKERS_VARIABLE, forked_map, hold_during_forks, thread_count, worker_count

PARENT = os.getpid()


@pytest.fixture
def forks():
    """Skip unless this process may fork now (Linux, two CPUs, no other thread left by an earlier test)."""
    if worker_count() < 2:
        others = ", ".join(t.name for t in threading.enumerate() if t is not threading.main_thread())
        pytest.skip(f"forking needs Linux, two CPUs and no other Python thread (running: {others or 'none'})")


def _square(k: int) -> np.ndarray:
    return np.arange(k, dtype=float) ** 2


def test_results_come_back_in_order_and_equal_the_serial_ones():
    tasks = [lambda k=k: _square(k) for k in (5, 1, 300, 0, 42)]
    side_by_side = forked_map(tasks, workers=2)
    in_order = forked_map(tasks, workers=1)
    assert len(side_by_side) == len(tasks)
    for a, b, k in zip(side_by_side, in_order, (5, 1, 300, 0, 42)):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, np.arange(k) ** 2)


def test_a_large_result_crosses_the_pipe_whole():
    big, small = forked_map([lambda: np.ones((600, 1000)), lambda: 0], workers=2)  # 4.8 MB: many pipe reads
    np.testing.assert_array_equal(big, np.ones((600, 1000)))
    assert small == 0


@pytest.mark.usefixtures("forks")
def test_tasks_run_in_other_processes():
    pids = forked_map([os.getpid] * 5, workers=2)
    assert PARENT not in pids
    assert 1 <= len(set(pids)) <= 2  # two workers take the five tasks between them


@pytest.mark.usefixtures("forks")
def test_a_worker_does_not_fork_again():
    def nested() -> tuple[int, list[int]]:
        return os.getpid(), forked_map([os.getpid, os.getpid], workers=2)

    (outer, inner), _ = forked_map([nested, nested], workers=2)
    assert outer != PARENT
    assert inner == [outer, outer]


def test_a_task_that_raises_raises_in_the_caller():
    def fails() -> None:
        raise ValueError("no such gain")

    with pytest.raises(ValueError, match="no such gain"):
        forked_map([lambda: 1, fails], workers=2)


def test_a_worker_that_dies_or_cannot_send_its_result_is_run_again_here():
    def dies_in_a_worker() -> str:
        if os.getpid() != PARENT:
            os._exit(3)
        return "here"

    unpicklable, _ = forked_map([lambda: lambda: 7, lambda: 0], workers=2)  # a lambda does not pickle
    assert forked_map([dies_in_a_worker, lambda: "there"], workers=2)[0] == "here"
    assert unpicklable() == 7


@pytest.mark.parametrize("workers", [1, 2])
def test_each_result_is_announced_once_as_it_arrives(workers):
    """``on_result`` sees every task's own result once: those that die in a worker after their rerun here."""

    def dies_in_a_worker() -> str:
        if os.getpid() != PARENT:
            os._exit(3)
        return "here"

    tasks = [lambda: _square(4), dies_in_a_worker, lambda: "there", lambda: _square(0)]
    seen: list[tuple[int, object]] = []
    results = forked_map(tasks, workers=workers, on_result=lambda i, r: seen.append((i, r)))
    assert sorted(i for i, _ in seen) == [0, 1, 2, 3]
    for i, value in seen:
        assert value is results[i]
    if workers == 1:
        assert [i for i, _ in seen] == [0, 1, 2, 3]  # in order here


@pytest.mark.usefixtures("forks")
def test_a_result_is_announced_before_a_slow_task_ends():
    import time

    def slow() -> float:
        time.sleep(1.0)
        return time.monotonic()

    arrived: dict[int, float] = {}
    results = forked_map([slow, lambda: 1], workers=2, on_result=lambda i, _r: arrived.setdefault(i, time.monotonic()))
    assert arrived[1] < results[0] <= arrived[0]  # the quick one was here while the slow one still slept


def test_one_worker_runs_everything_here(monkeypatch):
    monkeypatch.setenv(WORKERS_VARIABLE, "1")
    assert worker_count() == 1
    assert forked_map([os.getpid, os.getpid]) == [PARENT, PARENT]


def test_no_fork_outside_the_main_thread():
    seen: list[list[int]] = []
    thread = threading.Thread(target=lambda: seen.append(forked_map([os.getpid, os.getpid], workers=2)))
    thread.start()
    thread.join()
    assert seen == [[PARENT, PARENT]]


@pytest.mark.parametrize("text", ["0", "-2", "two", "1.5"])
def test_a_bad_worker_count_is_named(monkeypatch, text):
    monkeypatch.setenv(WORKERS_VARIABLE, text)
    with pytest.raises(SpecError, match=rf"{WORKERS_VARIABLE} must be a positive integer .*found '{text}'"):
        worker_count()


def _figure(title: str, scale: float) -> str:
    return f"<svg>{title} {scale:g}</svg>"


def test_figure_queue_fills_every_placeholder_with_its_own_figure():
    queue = FigureQueue()
    context = {
        "a": queue(_figure, "first", 1.0),
        "nested": [{"svg": queue(_figure, "second", scale=2.0)}, ("x", queue(_figure, "third", 3.0))],
        "plain": "text",
        "number": 4,
        "none": None,
    }
    assert len(queue) == 3
    assert "svg" not in context["a"]
    filled = queue.fill(context)
    assert filled == {
        "a": draw_now(_figure, "first", 1.0),
        "nested": [{"svg": "<svg>second 2</svg>"}, ("x", "<svg>third 3</svg>")],
        "plain": "text",
        "number": 4,
        "none": None,
    }


@pytest.mark.usefixtures("forks")
def test_a_worker_that_finishes_early_takes_the_next_tasks():
    import time

    def slow() -> int:
        time.sleep(1.0)
        return os.getpid()

    pids = forked_map([slow, os.getpid, os.getpid, os.getpid, os.getpid], workers=2)
    assert len(set(pids[1:])) == 1 and pids[1] != pids[0]  # the other worker took every quick task


def test_a_bad_worker_count_stops_a_run_as_bad_input(monkeypatch, tmp_path):
    import contextlib
    import io

    from pidsynth.cli import main

    monkeypatch.setenv(WORKERS_VARIABLE, "none")
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["demo", "--quiet", "--out", str(tmp_path / "out")])
    assert code == 2
    assert err.getvalue().strip().splitlines() == [
        f"the environment variable {WORKERS_VARIABLE} must be a positive integer (1: no worker processes), found 'none'"
    ]
    assert not (tmp_path / "out").exists()


@pytest.mark.usefixtures("forks")
def test_an_interrupted_caller_leaves_no_worker_behind(tmp_path):
    import time

    marks = [tmp_path / "a", tmp_path / "b"]

    def stuck(mark=marks[0]) -> None:
        mark.write_text(str(os.getpid()))
        time.sleep(60)

    def interrupt() -> None:
        while not all(m.exists() and m.read_text() for m in marks):
            time.sleep(0.01)
        raise KeyboardInterrupt

    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        forked_map([stuck, lambda: stuck(marks[1])], workers=2, meanwhile=interrupt)
    assert time.perf_counter() - t0 < 30
    for mark in marks:
        with pytest.raises(ProcessLookupError):
            os.kill(int(mark.read_text()), 0)


def test_shared_objects_come_back_as_the_callers_own():
    problem_like = {"plant": np.eye(3)}
    got = forked_map([lambda: (problem_like, 1), lambda: [problem_like]], workers=2, shared=[problem_like])
    assert got[0][0] is problem_like and got[1][0] is problem_like and got[0][1] == 1


def test_many_small_tasks_fit_the_queue():
    got = forked_map([lambda k=k: k * k for k in range(20000)], workers=2)
    assert got == [k * k for k in range(20000)]


def test_a_placeholder_inside_a_longer_string_is_an_error():
    queue = FigureQueue()
    with pytest.raises(RuntimeError, match="part of a longer string"):
        queue.fill({"caption": "see " + queue(_figure, "lost", 1.0)})


@pytest.mark.usefixtures("forks")
def test_a_registered_thread_is_paused_while_the_workers_are_forked():
    """A ticker thread (as the terminal's spinner) would keep the workers from forking; registered, it pauses."""
    from pidsynth.workers import hold_during_forks

    ticker: dict = {"thread": None, "done": None}
    log: list[str] = []

    def start() -> None:
        done = threading.Event()
        ticker["done"], ticker["thread"] = done, threading.Thread(target=done.wait, daemon=True)
        ticker["thread"].start()
        log.append("resumed")

    def stop() -> None:
        ticker["done"].set()
        ticker["thread"].join()
        log.append("paused")

    start()
    assert worker_count() == 1  # (the thread is running)
    release = hold_during_forks(stop, start)
    try:
        pids = forked_map([os.getpid, os.getpid], workers=2)
    finally:
        release()
        stop()
    assert PARENT not in pids
    assert log == ["resumed", "paused", "resumed", "paused"]


def test_threads_are_counted_beside_other_python_threads_but_not_inside_a_worker(monkeypatch):
    """Native threads need no fork: another Python thread leaves their count; a worker gets one."""
    monkeypatch.setenv(WORKERS_VARIABLE, "3")
    seen: list[tuple[int, int]] = []
    thread = threading.Thread(target=lambda: seen.append((thread_count(), worker_count())))
    thread.start()
    thread.join()
    assert seen == [(3, 1)]
    monkeypatch.setenv(WORKERS_VARIABLE, "1")
    assert thread_count() == 1


def test_idle_runs_after_the_tasks_without_workers(monkeypatch):
    monkeypatch.setenv(WORKERS_VARIABLE, "1")
    order: list[str] = []
    tasks = [lambda: order.append("task"), lambda: order.append("task")]
    forked_map(tasks, meanwhile=lambda: order.append("meanwhile"), idle=lambda: order.append("idle"))
    assert order == ["meanwhile", "task", "task", "idle"]


def test_idle_runs_here_while_the_workers_run_also_beside_a_paused_thread(forks):
    """A registered thread (a spinner's ticker) is paused for the fork: the workers still run the tasks."""
    here: list[tuple[str, int]] = []
    ticker: dict[str, threading.Thread | threading.Event] = {}

    def start() -> None:
        done = threading.Event()
        ticker["done"], ticker["thread"] = done, threading.Thread(target=done.wait)
        ticker["thread"].start()

    def pause() -> None:
        ticker["done"].set()
        ticker["thread"].join()

    start()
    release = hold_during_forks(pause, start)
    try:
        pids = forked_map(
            [os.getpid, os.getpid],
            meanwhile=lambda: here.append(("meanwhile", os.getpid())),
            idle=lambda: here.append(("idle", os.getpid())),
        )
    finally:
        release()
        pause()
    assert here == [("meanwhile", PARENT), ("idle", PARENT)]
    assert PARENT not in pids
    # (counted inside the workers: one each)
    assert forked_map([thread_count, thread_count]) == [1, 1]
