"""The report in a real browser: headless Chromium, network disabled.

Chromium opens the written ``report.html``; the test requires no console
message (the page has no script, so anything logged is the browser
complaining), no request leaving the page (read from Chromium's own NetLog),
a DOM with every section, and a non-blank full-page screenshot, saved under
pytest's temporary directory for a person to look at. A control page with a
console error and a remote image proves the two checks can fail.

Chromium (Debian's ``chromium``) is installed by ``.ci/run``: without it the
test fails in CI (``CI=true``) and is skipped elsewhere.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from run_cases import fopdt_pi_spec

from pidsynth.reports.html import SECTIONS

SPEC = fopdt_pi_spec("browser-check")

WIDTH = 1280
MAX_HEIGHT = 16000


@dataclass(frozen=True)
class BrowserRun:
    """What one headless Chromium run saw."""

    dom: str
    console: tuple[str, ...]
    page_requests: tuple[str, ...]


def _chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("chromium is not installed; .ci/run installs Debian's chromium package")
        pytest.skip("chromium is not installed (apt-get install chromium); required in CI")
    return exe


def _base_args(exe: str, profile: Path) -> list[str]:
    return [
        exe,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={profile}",
        # no name resolves: any request the page made could only fail
        "--host-resolver-rules=MAP * ~NOTFOUND",
        "--hide-scrollbars",
    ]


def _open(exe: str, page: Path, work: Path) -> BrowserRun:
    """Load ``page``; return its DOM, every console message and the requests the page itself made."""
    netlog = work / f"{page.stem}.netlog.json"
    args = _base_args(exe, work / f"profile-{page.stem}") + [
        "--enable-logging=stderr",
        "--v=0",
        f"--log-net-log={netlog}",
        "--dump-dom",
        page.as_uri(),
    ]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    console = tuple(line for line in proc.stderr.splitlines() if ":CONSOLE" in line)
    return BrowserRun(proc.stdout, console, _page_requests(netlog))


def _page_requests(netlog: Path) -> tuple[str, ...]:
    """URLs the page requested through the network stack (file:// loads never go there).

    The browser's own service traffic is in the log too; the page's requests are
    the URL jobs whose network isolation key is the page's file:// site.
    """
    text = netlog.read_text(encoding="utf-8")
    try:
        data = json.loads(text)
    except json.JSONDecodeError:  # a log cut short at exit lacks its closing brackets
        data = json.loads(text.rstrip().rstrip(",") + "]}")
    names = {v: k for k, v in data["constants"]["logEventTypes"].items()}
    out = []
    for ev in data.get("events", []):
        params = ev.get("params") or {}
        from_page = str(params.get("network_isolation_key", "")).startswith("file://")
        if names.get(ev.get("type")) == "URL_REQUEST_START_JOB" and "url" in params and from_page:
            out.append(params["url"])
    return tuple(out)


def _page_height(exe: str, page: Path, work: Path) -> int:
    """The rendered document height, from a copy of the page that writes it into its title."""
    probe = work / "height-probe.html"
    script = "<script>document.title = 'H' + document.documentElement.scrollHeight;</script></body>"
    probe.write_text(page.read_text(encoding="utf-8").replace("</body>", script), encoding="utf-8")
    args = _base_args(exe, work / "profile-probe") + [f"--window-size={WIDTH},900", "--dump-dom", probe.as_uri()]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, check=False)
    m = re.search(r"<title>H(\d+)</title>", proc.stdout)
    assert m, "could not measure the page height"
    return int(m.group(1))


def _screenshot(exe: str, page: Path, work: Path, height: int) -> Path:
    shot = work / "report-screenshot.png"
    args = _base_args(exe, work / "profile-shot") + [
        f"--window-size={WIDTH},{min(height, MAX_HEIGHT)}",
        f"--screenshot={shot}",
        page.as_uri(),
    ]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0 and shot.exists(), proc.stderr[-2000:]
    return shot


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("report-browser")


@pytest.fixture(scope="module")
def report_file(work) -> Path:
    from pidsynth.pipeline import run_spec
    from pidsynth.reports import write_report
    from pidsynth.spec import parse_spec

    return write_report(run_spec(parse_spec(SPEC, source="browser-check.yaml")), work / "out")


def test_checks_catch_console_errors_and_requests(work):
    exe = _chromium()
    control = work / "control.html"
    control.write_text(
        "<!DOCTYPE html><html><head><title>c</title></head><body><p>control</p>"
        '<img src="http://report-check.invalid/x.png" alt="">'
        '<script>console.error("control error")</script></body></html>',
        encoding="utf-8",
    )
    run = _open(exe, control, work)
    assert any("control error" in line for line in run.console)
    assert "http://report-check.invalid/x.png" in run.page_requests


def test_report_opens_cleanly_and_renders(report_file, work):
    exe = _chromium()
    run = _open(exe, report_file, work)
    assert run.console == ()
    assert run.page_requests == ()
    for ident, label in SECTIONS:
        assert f'id="{ident}"' in run.dom and label in run.dom
    # the headline figure, then the time, frequency, poles, plant and solver figures
    assert run.dom.count("<svg") == 8
    dom = run.dom
    assert dom.index('id="headline"') < dom.index('class="requirements"') < dom.index('id="baselines"')
    assert 'class="gain-effects"' in dom and "+10 %" in dom


def test_full_page_screenshot_is_not_blank(report_file, work):
    from matplotlib.image import imread

    exe = _chromium()
    height = _page_height(exe, report_file, work)
    assert height > 3000  # nine sections with eight figures
    shot = _screenshot(exe, report_file, work, height)
    print(f"report screenshot: {shot}")
    image = imread(shot)[..., :3]
    assert image.shape[0] == min(height, MAX_HEIGHT) and image.shape[1] == WIDTH
    grey = image.mean(axis=2)
    assert float(grey.std()) > 0.05
    # ink (text, lines, table rules) covers a real part of the page, spread over its length
    dark = grey < 0.6
    assert dark.mean() > 0.005
    bands = np.array_split(dark, 8, axis=0)
    assert sum(band.mean() > 0.001 for band in bands) >= 6
