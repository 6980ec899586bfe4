"""Interrupted runs lose nothing: SIGINT/SIGTERM during the solve and during writing.

A real ``python -m pidsynth.cli run`` child is stopped at a known point by the
``PIDSYNTH_TEST_PAUSE`` hook of :mod:`pidsynth.cli.run` (it blocks opening a
FIFO that nobody writes), the test reads the child's stderr line by line until
the child says it is paused, and then signals it: no sleeps, no races. The
earlier good outputs must stay byte-identical, the exit code must be 130
(SIGINT) or 143 (SIGTERM) with a one-line message and no traceback, and no
staging directory or temporary file may be left behind.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from run_cases import file_snapshot

from pidsynth.cli import main

REPO = Path(__file__).resolve().parents[1]

SPEC = """\
name: interrupted
plant: {expression: "1/(s+1)^2"}
sample_time: 20 ms
controller:
  loops:
    - {output: 0, structure: pi}
horizon: 8 s
requirements:
  - {type: overshoot, limit: 10 %}
  - {type: ms, limit: 1.6}
start: {rules: [simc]}
verification: {frequency_points: 300, oversample: 2}
outputs: {export: [json, c], report: true}
"""

pytestmark = pytest.mark.skipif(
    not hasattr(os, "mkfifo") or sys.platform == "win32", reason="needs POSIX signals and FIFOs"
)


@pytest.fixture(scope="module")
def good_run(tmp_path_factory):
    """A completed run whose outputs the interrupted runs must not touch."""
    root = tmp_path_factory.mktemp("interrupt")
    spec = root / "spec.yaml"
    spec.write_text(SPEC, encoding="utf-8")
    out = root / "good"
    assert main(["run", str(spec), "--out", str(out), "--quiet"]) in (0, 1)
    files = file_snapshot(out)
    assert {"result.json", "summary.txt", "report.html", "export/controllers.json"} <= set(files)
    return spec, out, files


def _start(spec: Path, out: Path, phase: str) -> subprocess.Popen:
    fifo = out.parent / f"{out.name}.fifo"
    os.mkfifo(fifo)
    env = dict(os.environ, PIDSYNTH_TEST_PAUSE=f"{phase}:{fifo}", PYTHONPATH=str(REPO))
    return subprocess.Popen(
        [sys.executable, "-m", "pidsynth.cli", "run", str(spec), "--out", str(out)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=out.parent,
    )


def _signal_when_paused(child: subprocess.Popen, phase: str, signum: int) -> tuple[int, list[str]]:
    lines = []
    try:
        for line in child.stderr:  # type: ignore[union-attr]
            lines.append(line.rstrip("\n"))
            if line.startswith(f"pidsynth: paused at {phase}"):
                child.send_signal(signum)
                break
        lines += [line.rstrip("\n") for line in child.stderr]  # type: ignore[union-attr]
        code = child.wait(timeout=300)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert any(line.startswith(f"pidsynth: paused at {phase}") for line in lines), "\n".join(lines)
    return code, lines


CASES = [
    ("solve", signal.SIGINT, 130, "interrupted"),
    ("solve", signal.SIGTERM, 143, "terminated"),
    ("write", signal.SIGINT, 130, "interrupted"),
    ("write", signal.SIGTERM, 143, "terminated"),
]


@pytest.fixture(scope="module")
def interrupted(good_run, tmp_path_factory):
    """Every case's child started at once (they run side by side), then each signalled where it paused."""
    spec, good, _ = good_run
    root = tmp_path_factory.mktemp("interrupted")
    children = []
    for k, (phase, _, _, _) in enumerate(CASES):
        out = root / f"out{k}"
        shutil.copytree(good, out)
        children.append((out, _start(spec, out, phase)))
    return {case: (out, *_signal_when_paused(child, case[0], case[1])) for (out, child), case in zip(children, CASES)}


@pytest.mark.parametrize("case", CASES, ids=[f"{c[0]}-{signal.Signals(c[1]).name}" for c in CASES])
def test_an_interrupted_run_keeps_the_earlier_outputs(good_run, interrupted, case):
    _, _, files = good_run
    _, _, code, word = case
    out, returned, lines = interrupted[case]
    assert returned == code, "\n".join(lines)
    text = "\n".join(lines)
    assert "Traceback" not in text, text
    messages = [line for line in lines if line.startswith("pidsynth: ") and "paused" not in line]
    assert len(messages) == 1 and word in messages[0] and "unchanged" in messages[0], text
    assert lines[-1] == messages[0], text
    assert file_snapshot(out) == files  # byte-identical, and nothing added (no staging dir, no .tmp file)
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]


def test_a_failed_run_keeps_the_earlier_outputs(good_run, tmp_path):
    """An error after the spec loaded (here: the plant cannot be stabilized) writes nothing."""
    _spec, good, files = good_run
    out = tmp_path / "out"
    shutil.copytree(good, out)
    bad = tmp_path / "bad.yaml"
    bad.write_text(SPEC.replace('"1/(s+1)^2"', '"1/(s-1)^2"'), encoding="utf-8")
    code = main(["run", str(bad), "--out", str(out), "--quiet"])
    assert code == 3
    assert file_snapshot(out) == files


def test_the_staged_writer_cleans_up_when_rendering_fails(good_run, tmp_path, monkeypatch):
    """A failure while rendering the report (after result.json was staged) leaves no trace."""
    import pidsynth.cli.run as run_command

    spec, good, files = good_run
    out = tmp_path / "out"
    shutil.copytree(good, out)

    def broken(result, out_dir):
        raise RuntimeError("renderer failed")

    monkeypatch.setattr(run_command, "write_report", broken)
    code = main(["run", str(spec), "--out", str(out), "--quiet"])
    assert code == 3
    assert file_snapshot(out) == files
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]


def test_names_in_a_spec_cannot_direct_writes_outside_the_output_directory(tmp_path):
    """The spec's name and loop names look like paths: every file still lands inside --out."""
    root = tmp_path / "root"
    (root / "specs").mkdir(parents=True)
    spec = root / "specs" / "spec.yaml"
    spec.write_text(
        SPEC.replace("name: interrupted", "name: ../../escape")
        .replace("{output: 0, structure: pi}", "{name: ../../evil, output: 0, structure: pi}")
        .replace("export: [json, c]", "export: []"),
        encoding="utf-8",
    )
    out = root / "out"
    assert main(["run", str(spec), "--out", str(out), "--quiet"]) in (0, 1)
    outside = {p for p in root.rglob("*") if out not in p.parents and p != out}
    assert outside == {root / "specs", spec}
    assert (out / "result.json").is_file() and not [p for p in out.rglob("*") if p.name.startswith(".")]


def test_a_loop_name_that_is_no_identifier_fails_the_c_export_and_writes_nothing(tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        SPEC.replace("{output: 0, structure: pi}", "{name: ../../evil, output: 0, structure: pi}").replace(
            "report: true", "report: false"
        ),
        encoding="utf-8",
    )
    out = tmp_path / "out"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(["run", str(spec), "--out", str(out), "--quiet"])
    assert code == 2 and "a loop name must be ASCII letters" in err.getvalue() and err.getvalue().count("\n") == 1
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["spec.yaml"]


def test_an_output_path_that_is_a_file_is_bad_input(good_run, tmp_path):
    spec, _, _ = good_run
    blocker = tmp_path / "out"
    blocker.write_text("not a directory", encoding="utf-8")
    code = main(["run", str(spec), "--out", str(blocker), "--quiet"])
    assert code == 2 and blocker.read_text(encoding="utf-8") == "not a directory"
