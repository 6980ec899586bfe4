"""``pidsynth report``: re-render the report from result.json and the spec, and its bad input."""

from __future__ import annotations

import json
import re

import pytest
from run_cases import fopdt_pi_spec

from pidsynth.cli import main
from pidsynth.reports.html import format_number

SPEC = fopdt_pi_spec("report-cli")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("report-cli")
    spec = root / "spec.yaml"
    spec.write_text(SPEC, encoding="utf-8")
    out = root / "out"
    assert main(["run", str(spec), "--out", str(out), "--quiet"]) == 0
    return spec, out


@pytest.fixture(scope="module")
def rendered(run_dir):
    spec, out = run_dir
    (out / "report.html").unlink(missing_ok=True)
    # the directory form of RESULT; report.html goes next to result.json by default
    assert main(["report", str(out), "--spec", str(spec)]) == 0
    return (out / "report.html").read_text(encoding="utf-8")


def _rows(page: str) -> dict[str, list[str]]:
    verdict = page[page.index('<section id="verdict">') : page.index('<section id="baselines">')]
    out = {}
    for key, body in re.findall(r'data-requirement="([^"]*)">(.*?)</tr>', verdict, re.DOTALL):
        out[key] = re.findall(r'<td class="num">([^<]*)</td>', body)
    return out


def test_rerendered_report_reproduces_the_stored_verdict(run_dir, rendered):
    _, out = run_dir
    data = json.loads((out / "result.json").read_text(encoding="utf-8"))
    rows = _rows(rendered)
    assert len(rows) == len(data["requirements"])
    for r in data["requirements"]:
        key = f"{r['name']}|{r['loop'] or 'all'}|{r['scenario'] or '–'}"
        measured, _margin, claimed = rows[key]
        # re-verifying the stored gains gives the run's verified value; the claim is the stored one
        assert measured == format_number(r["measured_display"])
        expected_claim = format_number(r["claimed_display"]) if r["claimed_display"] is not None else "–"
        assert claimed == expected_claim
    assert "✔ MET" in rendered
    assert data["solver"]["start_point"] in rendered


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d, spec: (d / "missing.json", spec), r"missing\.json"),
        (lambda d, spec: (_write(d / "bad.json", "{not json"), spec), r"not JSON .* expected a pidsynth result\.json"),
        (
            lambda d, spec: (_write(d / "old.json", json.dumps({"schema": 0})), spec),
            r"expected a pidsynth result\.json of schema 1",
        ),
        (
            lambda d, spec: (d / "out", _write(d / "other.yaml", SPEC.replace("report-cli", "other-name"))),
            r"the result is of 'report-cli' but the spec describes 'other-name'",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(run_dir, make, message, capsys):
    spec, out = run_dir
    result, spec_path = make(out.parent, spec)
    assert main(["report", str(result), "--spec", str(spec_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert re.search(message, err), err


def _write(path, text):
    path.write_text(text, encoding="utf-8")
    return path
