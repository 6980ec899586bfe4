"""``pidsynth run`` and ``pidsynth demo``: the full pipeline from the command line.

Registered on :data:`pidsynth.cli.common.app` by :mod:`pidsynth.cli`.

Nothing is lost on failure or interruption: every output is first written into
a staging directory inside the output directory, and only when all of them
exist are they renamed into place, with SIGINT and SIGTERM held back for those
few renames. An interrupted or failed run leaves the previous run's files as
they were and no temporary file behind.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import re
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

from pidsynth.cli.common import EXIT_OK, handle_errors
from pidsynth.errors import NotApplicableError
from pidsynth.export import write_exports
from pidsynth.pipeline import exit_code, run_spec
from pidsynth.reports import prepare_report, write_report
from pidsynth.results import result_dict, summary_text, write_outputs
from pidsynth.spec import Spec, load_spec, packaged_spec_path
from pidsynth.synthesis.result import SynthesisResult
from pidsynth.units import parse_quantity
from pidsynth.workers import hold_during_forks

# Test hook: "PHASE:FILE" makes a run stop at PHASE ("solve": once the NLP is built,
# "write": with result.json staged but nothing renamed) until FILE can be opened
# for reading (a FIFO blocks until a writer opens it), so that a test can interrupt
# it there without sleeping.
_HOOK_VARIABLE = "PIDSYNTH_TEST_PAUSE"
_STAGING_PREFIX = ".pidsynth-staging-"


def progress_printer(quiet: bool, *, console: Console | None = None) -> Callable[[str], None]:
    """The progress callback of a run: rich on a terminal, plain timestamped lines otherwise.

    On a terminal (``console`` is a rich ``Console``, default stderr's) every
    message stays as a log line above a spinner that names the current phase
    (model build, starts, verification, outputs); the spinner ends with the
    synthesis' final ``done`` message and at exit. Elsewhere (CI logs, pipes)
    each message is one ``[  1.23 s] message`` line on stderr.
    """
    start = time.perf_counter()
    if quiet:
        return lambda message: None
    if console is None:
        console = Console(stderr=True)
    if not console.is_terminal:

        def plain(message: str) -> None:
            typer.echo(f"[{time.perf_counter() - start:6.2f} s] {message}", err=True)

        return plain

    # (the spinner is redrawn by a ticker of our own, which the worker processes' forks can pause: rich's
    # own refresh thread cannot be waited for, and a process with another thread does not fork)
    bar = Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
        auto_refresh=False,
        redirect_stdout=False,  # (the run's summary goes to stdout, wherever that is redirected)
    )
    task = bar.add_task("reading the spec", total=None)
    state = {"live": False}
    ticker: dict[str, Any] = {"thread": None, "done": None, "release": None}

    def tick(done: threading.Event) -> None:
        try:
            while not done.wait(0.1):
                bar.refresh()
        except Exception:  # (a terminal gone away: the spinner ends, the run goes on)
            return

    def tick_start() -> None:
        if state["live"] and ticker["thread"] is None:
            done = threading.Event()
            thread = threading.Thread(target=tick, args=(done,), daemon=True, name="progress")
            ticker["done"], ticker["thread"] = done, thread
            thread.start()

    def tick_stop() -> None:
        if ticker["thread"] is not None:
            ticker["done"].set()
            ticker["thread"].join()
            ticker["thread"] = None

    def stop() -> None:
        tick_stop()
        if ticker["release"] is not None:
            ticker["release"]()
            ticker["release"] = None
        if state["live"]:
            state["live"] = False
            bar.stop()

    def phase(message: str) -> str:
        if message.startswith("spec "):
            return "computing the classical starting points"
        if message.startswith("starting points"):
            return "building the NLP model"
        if message.startswith(("NLP built", "start ", "grid refinement", "smoothing at")) or message.endswith(
            "baselines verified"
        ):
            # (the baselines are verified while the starts are solved)
            return "solving from the ranked starts, then verifying"
        if message.startswith("done in"):
            return "writing the outputs"
        if message.startswith("rendering the report"):
            return "rendering the report"
        return "synthesizing"

    def say(message: str) -> None:
        if not state["live"] and not message.startswith(("done in", "wrote ")):
            state["live"] = True
            bar.start()
            ticker["release"] = hold_during_forks(tick_stop, tick_start)
            tick_start()
            if not state.get("at_exit"):
                state["at_exit"] = True
                atexit.register(stop)
        if state["live"]:
            bar.update(task, description=phase(message), refresh=True)
        elapsed = time.perf_counter() - start
        console.print(f"[dim]{elapsed:6.2f} s[/dim] {message}", highlight=False)
        if message.startswith(("done in", "wrote ")):
            stop()

    return say


def _pause(phase: str) -> None:
    """The test hook (see ``_HOOK_VARIABLE``); nothing unless the variable names this phase."""
    setting = os.environ.get(_HOOK_VARIABLE, "")
    name, _, path = setting.partition(":")
    if name != phase or not path:
        return
    typer.echo(f"pidsynth: paused at {phase}", err=True)
    with open(path, encoding="utf-8") as handle:
        handle.read()


def _with_hooks(say: Callable[[str], None]) -> Callable[[str], None]:
    def hooked(message: str) -> None:
        say(message)
        if message.startswith("NLP built"):
            _pause("solve")

    return hooked


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block ends (where the platform allows it)."""
    block = getattr(signal, "pthread_sigmask", None)
    if block is None:
        yield
        return
    wanted = {signal.SIGINT, signal.SIGTERM}
    previous = block(signal.SIG_BLOCK, wanted)
    try:
        yield
    finally:
        block(signal.SIG_SETMASK, previous)


def export_record(result: SynthesisResult, spec: Spec) -> dict[str, Any]:
    """The ``exports`` entry of result.json: the formats asked for, those written, and why none were.

    A design with an unstable closed loop, or a continuous-time one (it has no
    recurrence), exports nothing, and the run goes on: the default outputs ask
    for the json export, so failing there would fail every continuous-time spec.

    Returns
    -------
    dict
        ``requested`` and ``written`` (lists of format names) and ``skipped``
        (the reason nothing was written, or None).
    """
    requested = [getattr(f, "value", str(f)) for f in spec.outputs.export]
    skipped = None
    if requested and not result.verdict.stable:
        skipped = "the design's closed loop is unstable"
    elif requested and result.problem.dt is None:
        skipped = "a continuous-time design has no recurrence; give the spec a sample_time to export one"
    return {"requested": requested, "written": [] if skipped else requested, "skipped": skipped}


def write_run_outputs(result: SynthesisResult, spec: Spec, out: Path, say: Callable[[str], None]) -> list[Path]:
    """Write result.json, summary.txt, the exports and the report of a run into ``out``, all or nothing.

    Everything is rendered into a staging directory inside ``out`` first; the
    files are then renamed into place with SIGINT/SIGTERM held back. Returns
    the final paths. On any failure or interruption before the renames,
    ``out`` is left as it was (no partial or temporary file).
    """
    out = Path(out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=_STAGING_PREFIX, dir=out))
    committed = False
    try:
        staged: list[Path] = []

        def write_the_rest() -> None:
            exports = export_record(result, spec)
            staged.extend(write_outputs(result, stage, exports=exports))
            _pause("write")
            if exports["skipped"] is not None:
                say(f"no controller code exported: {exports['skipped']}")
            elif spec.outputs.export:
                staged.extend(
                    write_exports(result, stage, tuple(spec.outputs.export), advice=result.problem.dt is not None)
                )

        if spec.outputs.report:
            say("rendering the report")
            # (the other files are written while the report's figures are drawn)
            report = write_report(result, stage, meanwhile=write_the_rest)
            staged.append(report)
        else:
            write_the_rest()
        relative = [Path(p).resolve().relative_to(stage.resolve()) for p in staged]
        final = [out / r for r in relative]
        with _signals_held():
            for source, target in zip(staged, final):
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(source, target)
            committed = True
        return final
    finally:
        shutil.rmtree(stage, ignore_errors=True)
        if created and not committed:
            with contextlib.suppress(OSError):  # only if still empty
                out.rmdir()


def _run(spec_path: Path, out: Path, *, quiet: bool, as_json: bool, time_limit: float | None = None) -> int:
    say = progress_printer(quiet or as_json)
    spec = load_spec(spec_path)
    say(f"spec {spec_path} loaded")
    limit = {} if time_limit is None else {"time_limit": time_limit}
    # (the report's set-up is done while the synthesis waits for its workers; the figures' workers inherit it)
    prepare = prepare_report if spec.outputs.report else None
    result = run_spec(spec, progress=_with_hooks(say), meanwhile=prepare, **limit)
    paths = write_run_outputs(result, spec, out, say)
    for p in paths:
        say(f"wrote {p}")
    if as_json:
        typer.echo(json.dumps(result_dict(result, exports=export_record(result, spec)), indent=2, allow_nan=False))
    elif not quiet:
        typer.echo(summary_text(result, exports=export_record(result, spec)), nl=False)
    return exit_code(result)


@handle_errors
def run(
    spec: Annotated[Path, typer.Argument(help="The YAML spec file.", show_default=False, metavar="SPEC")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output directory.")] = Path("pidsynth-out"),
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress or summary.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print result.json to stdout.")] = False,
    time_limit: Annotated[
        str | None,
        typer.Option(
            "--time-limit",
            metavar="TIME",
            help="Wall-clock limit of the whole synthesis, e.g. 30s or 2min; the best verified design so far "
            "is written with status time_limit.",
        ),
    ] = None,
) -> None:
    """Synthesize, verify and write DIR/result.json and DIR/summary.txt.

    Exit code 0: every requirement verified as met; 1: best compromise, some
    requirement not met; 2: bad input; 3: solver or internal failure, or the
    time limit ran out (status time_limit); 130/143: interrupted (SIGINT/SIGTERM),
    earlier outputs left as they were.
    """
    code = _run(spec, out, quiet=quiet, as_json=as_json, time_limit=_time_limit(time_limit))
    if code != EXIT_OK:
        raise typer.Exit(code)


@handle_errors
def demo(
    out: Annotated[Path, typer.Option("--out", "-o", help="Output directory.")] = Path("pidsynth-demo"),
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress or summary.")] = False,
    model: Annotated[
        bool,
        typer.Option(
            "--model",
            help="Use the stage written as equations (the packaged xytheta-stage-model spec, plant kind model) "
            "instead of the built-in stage: the same linear plant and problem.",
        ),
    ] = False,
) -> None:
    """Run the built-in X–Y–θ flexure-stage spec end to end into ./pidsynth-demo/.

    With --model the stage comes from its equations (the packaged spec
    xytheta-stage-model, plant kind model), linearized to the same plant.
    """
    name = "xytheta-stage-model" if model else "xytheta-stage"
    code = _run(packaged_spec_path(name), out, quiet=quiet, as_json=False)
    if code != EXIT_OK:
        raise typer.Exit(code)


def _time_limit(text: str | None) -> float | None:
    """``"30s"``, ``"30 s"``, ``"2min"`` or ``"500ms"`` -> seconds; bad values are bad input (exit 2)."""

    if text is None:
        return None
    spaced = re.sub(r"^\s*([-+]?[\d.]+(?:[eE][-+]?\d+)?)\s*([A-Za-zµ]+)\s*$", r"\1 \2", text)
    try:
        seconds = parse_quantity(spaced, "time")
    except ValueError as exc:
        raise NotApplicableError(f"--time-limit: {exc}") from None
    if not seconds > 0:
        raise NotApplicableError(f"--time-limit: expected a positive time such as 30s, found {text!r}")
    return seconds


__all__ = ["demo", "export_record", "run", "write_run_outputs"]
