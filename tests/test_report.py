"""The HTML report: structure, self-containedness, and numbers checked against independent computations.

The report of a small sampled PI loop on ``e^{-s}/(s + 1)`` is rendered once
per module. Its PI recurrence is checked against the closed-form Tustin
coefficients and its plotted gain and phase margins against python-control's
``stability_margins`` of the same sampled loop built by hand.
"""

from __future__ import annotations

import copy
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from run_cases import EXTERNAL

from pidsynth.reports import render_html, report_context, write_report
from pidsynth.reports.html import SECTIONS, format_number
from pidsynth.reports.plots import (
    LoopCurves,
    Trace,
    crossings,
    figure,
    plot_nyquist,
    to_svg,
)

SISO_SPEC = """
schema: 1
name: siso-report
plant:
  fopdt: {K: 1, T: 1 s, L: 1 s}
sample_time: 50 ms
controller:
  method: tustin
  loops:
    - {output: 0, structure: pi}
scenarios:
  - {name: step, size: 1}
horizon: 20 s
requirements:
  - {type: overshoot, limit: 10 %}
  - {type: settling_time, limit: 12 s, band: 2 %}
  - {type: ms, limit: 1.6}
start:
  rules: [amigo]
"""


@pytest.fixture(scope="module")
def result():
    from pidsynth.pipeline import run_spec
    from pidsynth.spec import parse_spec

    return run_spec(parse_spec(SISO_SPEC, source="siso-report.yaml"))


@pytest.fixture(scope="module")
def context(result):
    return report_context(result)


@pytest.fixture(scope="module")
def page(context):
    return render_html(context)


def _section(page: str, ident: str) -> str:
    start = page.index(f'<section id="{ident}">')
    return page[start : page.index("</section>", start)]


# ---------------------------------------------------------------------- structure
def test_every_section_present_in_reading_order(page):
    positions = [page.index(f'<section id="{ident}">') for ident, _ in SECTIONS]
    assert positions == sorted(positions)
    for ident, label in SECTIONS:
        assert f"<h2>{label}</h2>" in page
        assert f'href="#{ident}"' in page
    assert len(SECTIONS) == 9


def test_headline_opens_the_report_before_the_tables(page, result, context):
    verdict = _section(page, "verdict")
    assert verdict.index('class="verdict') < verdict.index('id="headline"') < verdict.index('class="requirements"')
    headline = context["headline"]
    met = [b for b in result.baselines if b.verdict.met]
    best = min(met or result.baselines, key=lambda b: b.verdict.objective)
    assert headline["baseline"] == best.rule
    assert f"for the best classical baseline, {best.rule}" in verdict
    # the headline's overshoot is the verdict's verified overshoot of the same loop
    (row,) = [r for r in result.verdict.requirements if r.name == "overshoot"]
    (shown,) = [m for m in headline["loops"][0]["metrics"] if m["name"].startswith("overshoot")]
    assert shown["optimum"] == format_number(row.measured * 100, 4)
    assert headline["svg"].startswith("<svg") and "<title>" in headline["svg"]


def test_every_requirement_row_present(page, result):
    verdict = _section(page, "verdict")
    rows = re.findall(r'data-requirement="([^"]*)"', verdict)
    expected = [f"{r.name}|{r.loop or 'all'}|{r.scenario or '–'}" for r in result.verdict.requirements]
    assert rows == expected
    # the spec's three requirements plus the closed-loop stability the verifier always adds
    assert {r.split("|")[0] for r in rows} == {"overshoot", "settling_time", "ms", "stability"}


def test_verdict_uses_symbol_and_words_not_colour_only(page, result):
    verdict = _section(page, "verdict")
    assert result.met  # the small PI loop meets these mild requirements
    assert "✔ MET" in verdict
    assert verdict.count("✔ pass") == len(result.verdict.requirements)
    assert "✘" not in verdict


def test_failed_requirement_is_marked_with_cross_and_text(context):
    # the template on a context with one requirement flipped to failed
    ctx = copy.deepcopy(context)
    ctx["met"] = False
    ctx["status"] = "not_met"
    ctx["requirements"][0]["met"] = False
    ctx["failed"] = [ctx["requirements"][0]]
    verdict = _section(render_html(ctx), "verdict")
    assert "✘ NOT MET (not_met): 1 requirement verified as failed" in verdict
    assert verdict.count("✘ FAIL") == 1
    assert 'class="req failrow"' in verdict


def test_an_infeasible_spec_says_in_the_report_by_how_much_each_requirement_misses():
    from pidsynth.pipeline import run_spec
    from pidsynth.spec import parse_spec

    # settling within 3 s is out of reach with 1 s of dead time, 1 % overshoot and Ms <= 1.6
    text = SISO_SPEC.replace("limit: 10 %", "limit: 1 %").replace("limit: 12 s", "limit: 3 s")
    infeasible = run_spec(parse_spec(text, source="infeasible.yaml"))
    assert not infeasible.verdict.met
    page = render_html(report_context(infeasible))
    verdict = _section(page, "verdict")
    for r in infeasible.verdict.failed():
        req = r.requirement
        # the miss in the report's own words, computed here from the verified value and the limit
        excess = (r.measured - r.limit) if req.upper else (r.limit - r.measured)
        assert excess > 0
        assert req.describe_miss(r.measured) in verdict
        if req.unit == "s" and math.isfinite(excess) and excess < 1:
            assert f"misses it by {excess * 1e3:.3g} ms" in verdict
        elif req.unit == "s" and math.isfinite(excess):
            assert f"misses it by {excess:.4g} s" in verdict


def test_no_external_reference_anywhere(page):
    for pattern in EXTERNAL:
        assert not pattern.search(page), f"external reference {pattern.pattern!r} in the report"
    assert "<script" not in page.lower()
    assert page.startswith("<!DOCTYPE html>")


@pytest.mark.parametrize(
    "html",
    [
        '<img src="https://example.org/x.png">',
        '<link rel="stylesheet" href="style.css">',
        "<style>@import 'a.css';</style>",
        '<a href="//cdn.example/x">',
        '<div style="background: url(pic.png)">',
    ],
)
def test_external_patterns_catch_requests(html):
    assert any(p.search(html) for p in EXTERNAL)


def test_figures_inline_svg_with_titles(page):
    svgs = re.findall(r"<svg\b[^>]*>", page)
    # headline + 1 time figure + Bode, Nyquist, |S||T| + poles + plant Bode + convergence
    assert len(svgs) == 8
    assert all('role="img"' in s and "aria-label=" in s for s in svgs)
    assert "xmlns" not in page and "<?xml" not in page and "DOCTYPE svg" not in page


def test_limits_and_legends_drawn(page):
    time = _section(page, "time")
    for label in ("overshoot limit", "settling band", "target", "optimum", "amigo"):
        assert f">{label}<" in time or label in time
    freq = _section(page, "frequency")
    assert "Ms = 1.6 circle" in freq
    assert "Ms limit 1.6" in freq
    assert "PM " in freq and "GM " in freq
    assert "unit circle" in _section(page, "poles")
    assert "root locus" in _section(page, "poles")


def test_baseline_table_lists_each_rule_and_improvement(page, result):
    section = _section(page, "baselines")
    for b in result.baselines:
        assert b.rule in section
    base = result.baselines[0].verdict.objective
    better = 100 * (base - result.verdict.objective) / abs(base)
    assert f"{format_number(better, 3)} %" in section


# ---------------------------------------------------------------------- numbers against independent computations
def test_recurrence_equals_closed_form_tustin_pi(page, result):
    g = result.gains[0]
    T = 0.05
    # Tustin PI, 1-DOF: u_k = u_{k-1} + (kp + ki T/2) e_k + (ki T/2 - kp) e_{k-1}
    b0, b1 = g.kp + g.ki * T / 2, g.ki * T / 2 - g.kp
    section = _section(page, "controllers")
    table = re.findall(
        r"<tr><td>(\d)</td><td class=\"num\">([^<]*)</td><td class=\"num\">([^<]*)</td>"
        r"<td class=\"num\">([^<]*)</td></tr>",
        section,
    )
    values = {int(j): (br, by, a) for j, br, by, a in table}

    def num(text: str) -> float:
        return float(text.replace("−", "-"))

    assert num(values[0][1]) == pytest.approx(b0, rel=1e-10)
    assert num(values[1][1]) == pytest.approx(b1, rel=1e-10)
    assert num(values[0][0]) == pytest.approx(b0, rel=1e-10)  # b = 1: the setpoint path equals the feedback path
    assert (num(values[0][2]), num(values[1][2])) == (1.0, -1.0)
    assert "Sample time T = 0.05 s, method tustin" in section
    assert "<details>" in section and "class " in section  # generated Python, collapsible


def test_plotted_margins_match_python_control(page, result):
    import control

    g = result.gains[0]
    T = 0.05
    a = math.exp(-T)
    C = control.tf([g.kp + g.ki * T / 2, g.ki * T / 2 - g.kp], [1, -1], T)
    # exact ZOH of e^{-s}/(s + 1) with T = 50 ms: 20 whole samples of delay
    G = control.tf([1 - a], [1, -a], T) * control.tf([1], [1] + [0] * 20, T)
    gm, pm, _, w_phase, w_gain, _ = control.stability_margins(C * G)
    text = _section(page, "frequency")
    m = re.search(r"gain crossover (\S+) rad/s, PM (\S+)°;\s*phase crossover (\S+) rad/s, GM (\S+) dB", text)
    assert m, "margins paragraph missing"
    wc, pm_r, w180, gm_db = (float(v.replace("−", "-")) for v in m.groups())
    assert pm_r == pytest.approx(pm, abs=0.2)
    assert wc == pytest.approx(w_gain, rel=5e-3)
    assert gm_db == pytest.approx(20 * math.log10(gm), abs=0.05)
    assert w180 == pytest.approx(w_phase, rel=5e-3)


def test_poles_section_reports_spectral_radius(page, result):
    import control

    g = result.gains[0]
    T = 0.05
    a = math.exp(-T)
    C = control.tf([g.kp + g.ki * T / 2, g.ki * T / 2 - g.kp], [1, -1], T)
    G = control.tf([1 - a], [1, -a], T) * control.tf([1], [1] + [0] * 20, T)
    radius = float(np.max(np.abs(control.poles(control.feedback(C * G, 1)))))
    m = re.search(r"largest \|z\| = (\S+) \(stable", _section(page, "poles"))
    assert m
    assert float(m.group(1)) == pytest.approx(radius, rel=1e-5)


# ---------------------------------------------------------------------- plot helpers
def test_crossings_of_integrator_with_delay():
    # L(s) = e^{-0.1 s}/s: wc = 1 rad/s, PM = 90 - 5.73 = 84.27 deg; w180 = 5 pi, GM = 5 pi (standard example)
    w = np.logspace(-2, 2, 20000)
    L = np.exp(-0.1j * w) / (1j * w)
    wc, pm, w180, gm = crossings(w, L)
    assert wc == pytest.approx(1.0, rel=1e-4)
    assert pm == pytest.approx(90 - 0.1 * 180 / math.pi, abs=1e-2)
    assert w180 == pytest.approx(5 * math.pi, rel=1e-4)
    assert gm == pytest.approx(5 * math.pi, rel=1e-3)


def test_crossings_absent_when_loop_never_crosses():
    w = np.logspace(-2, 2, 500)
    wc, pm, w180, gm = crossings(w, 0.5 / (1 + 1j * w))  # |L| < 1 everywhere, phase above -90 deg
    assert (wc, pm, w180, gm) == (None, None, None, None)


def test_to_svg_is_inline_and_titled():
    fig, axes = figure(1, 1, width=3, height=2)
    axes[0, 0].plot([0, 1], [0, 1], label="line")
    axes[0, 0].legend()
    svg = to_svg(fig, 'a "title" <here>')
    assert svg.startswith("<svg ")
    assert svg.rstrip().endswith("</svg>")
    assert "<title>a &quot;title&quot; &lt;here&gt;</title>" in svg
    assert "http" not in svg and "xlink" not in svg and "<metadata" not in svg


def test_nyquist_ms_circle_is_optional():
    w = np.logspace(-1, 1, 50)
    curves = [LoopCurves(Trace("optimum", "#000000", optimum=True), w, 2 / (1j * w * (1j * w + 1)))]
    assert "Ms = 1.4 circle" in plot_nyquist("n", curves, 1.4)
    assert "circle" not in plot_nyquist("n", curves, None).split("</title>", 1)[1]


def test_write_report(tmp_path: Path, context, result, monkeypatch):
    from pidsynth.reports import html

    def ready(_result, *, meanwhile=None):  # skip re-drawing the figures
        if meanwhile is not None:
            meanwhile()
        return context

    monkeypatch.setattr(html, "report_context", ready)
    done = []
    path = write_report(result, tmp_path / "out", meanwhile=lambda: done.append(True))
    assert path == tmp_path / "out" / "report.html"
    assert path.read_text(encoding="utf-8") == render_html(context)
    assert done == [True]


def test_stage_report_shows_physical_parameters_and_allocation():
    """The stage's parameters (with units) and its allocation matrix appear in the plant section."""
    import re

    from pidsynth.pipeline import problem_from_spec
    from pidsynth.plant.xytheta import XYThetaParameters, default_allocation
    from pidsynth.reports.html import _plant
    from pidsynth.spec import load_spec, packaged_spec_path

    problem = problem_from_spec(load_spec(packaged_spec_path()))
    plant = _plant(problem, np.logspace(0, 3, 50))
    names = {q["name"]: q for q in plant["parameters"]}
    assert names["mass"]["unit"] == "kg" and float(names["mass"]["value"]) == XYThetaParameters().mass
    assert float(names["lever_x"]["value"]) == pytest.approx(0.002)  # the demo's override
    expected = default_allocation(XYThetaParameters(lever_x=0.002, lever_y=0.002))
    got = np.array(
        [[float(re.sub("[^0-9eE+.-]", "", v.replace("−", "-"))) for v in row] for row in plant["allocation"]]
    )
    np.testing.assert_allclose(got, expected, rtol=1e-3)


# ---------------------------------------------------------------------- interaction (MIMO plants)
# A 2 x 2 plant with one state per element, G(s) = [[2/(s+1), 0.25/(s+0.5)], [0.1/(s+0.25), 2/(s+2)]],
# and a stored PI design on the diagonal pairing: verified (no synthesis), so the report is quick. By hand:
# G(0) = K = [[2, 0.5], [0.4, 1]], RGA = K ∘ (K⁻¹)ᵀ (Bristol 1966) with λ11 = 1/(1 - 0.5·0.4/2) = 10/9, the
# Niederlinski index of the diagonal pairing det K / (2·1) = 0.9 and of the crossed one 1/λ12 = -9.
MIMO_GAIN = np.array([[2.0, 0.5], [0.4, 1.0]])
MIMO_POLES = np.array([[1.0, 0.5], [0.25, 2.0]])
MIMO_SPEC = """
schema: 1
name: mimo-report
plant:
  state_space:
    A: [[-1, 0, 0, 0], [0, -0.5, 0, 0], [0, 0, -0.25, 0], [0, 0, 0, -2]]
    B: [[1, 0], [0, 1], [1, 0], [0, 1]]
    C: [[2, 0.25, 0, 0], [0, 0, 0.1, 2]]
  inputs: [steam, reflux]
  outputs: [top, bottom]
controller:
  loops:
    - {output: top, input: steam, structure: pi, gains: {kp: 1, ki: 1}}
    - {output: bottom, input: reflux, structure: pi, gains: {kp: 0.5, ki: 1}}
horizon: 20 s
requirements:
  - {type: phase_margin, limit: 30 deg}
"""


def _stored_result(text: str):
    """The verified result of a spec's stored gains, as ``pidsynth report`` rebuilds one (no solver run)."""
    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import parse_spec
    from pidsynth.synthesis.result import SolverReport, SynthesisResult, SynthesisStatus
    from pidsynth.testing import stored_design
    from pidsynth.verification.robust import verify_gains

    spec = parse_spec(text, source="mimo-report.yaml")
    gains, _ = stored_design(spec)
    problem = problem_from_spec(spec)
    verdict, evaluation = verify_gains(problem, list(gains))
    solver = SolverReport("stored", 0, 0.0, 0.0, "stored gains", ("stored gains",), ())
    status = SynthesisStatus.from_verdict(verdict)
    return SynthesisResult(problem, status, tuple(gains), verdict, solver, (), (), evaluation)


@pytest.fixture(scope="module")
def mimo_context():
    return report_context(_stored_result(MIMO_SPEC))


@pytest.fixture(scope="module")
def mimo_page(mimo_context):
    return render_html(mimo_context)


def _interaction_block(page: str) -> str:
    start = page.index('<div class="interaction" id="interaction">')
    return page[start : page.index("</div>", start)]


def _cell_number(text: str) -> float:
    return float(text.replace("−", "-").split()[0])


def _hand_crossover(loop: int) -> float:
    """|L_i(jω)| = 1, loop i broken with the other closed: L_1 = C1 (g11 - g12 g21 C2 / (1 + C2 g22))."""
    from scipy.optimize import brentq

    def magnitude(w: float) -> float:
        g = MIMO_GAIN * MIMO_POLES / (1j * w + MIMO_POLES)
        c = (1.0 + 1.0 / (1j * w), 0.5 + 1.0 / (1j * w))
        i, j = loop, 1 - loop
        return abs(c[i] * (g[i, i] - g[i, j] * g[j, i] * c[j] / (1 + c[j] * g[j, j]))) - 1.0

    return float(brentq(magnitude, 0.1, 10.0))


def test_interaction_block_in_the_plant_section_of_a_mimo_report(mimo_page):
    plant = _section(mimo_page, "plant")
    assert '<div class="interaction" id="interaction">' in plant
    block = _interaction_block(mimo_page)
    assert "<h3>Interaction</h3>" in block
    assert "Steady-state RGA Λ(G(0))" in block
    assert "the spec's pairing</th><td>top ← steam, bottom ← reflux: rank 1 of 2" in block


def test_interaction_numbers_match_the_hand_computation(mimo_context):
    ia = mimo_context["interaction"]
    rga = MIMO_GAIN * np.linalg.inv(MIMO_GAIN).T
    assert rga[0, 0] == pytest.approx(10 / 9, rel=1e-12)
    got = np.array([[_cell_number(c["text"]) for c in row] for row in ia["rga"]])
    np.testing.assert_allclose(got, rga, rtol=2e-3)  # three significant digits shown
    assert [[c["paired"] for c in row] for row in ia["rga"]] == [[True, False], [False, True]]
    assert _cell_number(ia["condition_number"]) == pytest.approx(np.linalg.cond(MIMO_GAIN), rel=1e-3)
    assert _cell_number(ia["chosen"]["niederlinski"]) == pytest.approx(0.9, rel=1e-3)
    best, crossed = ia["pairings"]
    assert best["chosen"] and best["viable"] and best["rank"] == 1
    assert not crossed["viable"] and _cell_number(crossed["niederlinski"]) == pytest.approx(-9.0, rel=1e-3)
    assert any(r.startswith("negative RGA element λ(top, reflux)") for r in crossed["reasons"])
    assert ia["warnings"] == []  # a viable pairing and small RGA elements


def test_rga_shown_at_each_loops_verified_crossover(mimo_context, mimo_page):
    ia = mimo_context["interaction"]
    assert [f["loop"] for f in ia["at_crossover"]] == ["top", "bottom"]
    for k, f in enumerate(ia["at_crossover"]):
        w = _hand_crossover(k)
        assert _cell_number(f["omega"]) == pytest.approx(w, rel=1e-3)
        g = MIMO_GAIN * MIMO_POLES / (1j * w + MIMO_POLES)
        magnitude = np.array([[_cell_number(v) for v in row] for row in f["rows"]])
        np.testing.assert_allclose(magnitude, np.abs(g * np.linalg.inv(g).T), rtol=5e-3)
    block = _interaction_block(mimo_page)
    assert block.count('<table class="rga crossover"') == 2
    assert 'data-loop="top"' in block and "the verified crossover of loop top" in block


def test_ruled_out_spec_pairing_is_a_warning_in_the_report(mimo_context):
    from pidsynth.pipeline import problem_from_spec
    from pidsynth.reports.interaction import interaction_context
    from pidsynth.spec import parse_spec

    crossed = MIMO_SPEC.replace("output: top, input: steam", "output: top, input: reflux").replace(
        "output: bottom, input: reflux", "output: bottom, input: steam"
    )
    ia = interaction_context(problem_from_spec(parse_spec(crossed)), None)
    assert ia is not None and ia["chosen"]["rank"] == 2 and not ia["chosen"]["viable"]
    assert ia["at_crossover"] == [] and ia["without_crossover"] == ["top", "bottom"]
    ctx = copy.deepcopy(mimo_context)
    ctx["interaction"] = ia
    block = _interaction_block(render_html(ctx))
    (warning,) = re.findall(r'<p class="warning">⚠ Warning: ([^<]*)</p>', block)
    assert warning.startswith("the chosen pairing top &lt;- reflux, bottom &lt;- steam is ruled out")
    assert "✘ ruled out" in block and "rank 2 of 2" in block


def test_no_interaction_block_for_a_single_loop(context, page):
    assert context["interaction"] is None
    assert 'id="interaction"' not in page


def test_mimo_report_has_a_root_locus_per_loop(mimo_page):
    poles = _section(mimo_page, "poles")
    for name in ("top", "bottom"):
        assert f'<figure class="locus" data-loop="{name}"><svg' in poles


def test_model_plant_report_says_linearized_and_warns_of_the_rhp_zero():
    from pidsynth.analysis.zeros import transmission_zeros
    from pidsynth.pipeline import run_spec
    from pidsynth.spec import load_spec

    spec = load_spec(Path(__file__).resolve().parents[1] / "examples" / "quadruple_tank_nonminimum_phase.pidsynth.yaml")
    result = run_spec(spec)
    plant = _section(render_html(report_context(result)), "plant")
    assert 'class="linearized"' in plant and "deviations from that" in plant
    assert [name for name, _, _ in result.problem.operating_point] == ["h1", "h2", "h3", "h4", "v1", "v2", "y1", "y2"]
    assert '<table class="operating-point">' in plant and "<td>h1</td>" in plant
    (rhp,) = transmission_zeros(result.problem.manipulated_plant()).right_half_plane
    (shown,) = re.findall(r'data-zero="([^"]+)"', plant)
    assert float(shown.split()[0]) == pytest.approx(rhp.real, rel=1e-5)


def test_prepare_report_sets_matplotlib_up_in_this_process():
    """The report's set-up (done while a synthesis waits for its workers) leaves the SVG backend loaded."""
    # (in a fresh process: this one may have drawn figures already)
    code = (
        "import sys; from pidsynth.reports import prepare_report; "
        "assert 'matplotlib' not in sys.modules; prepare_report(); "
        "assert 'matplotlib.backends.backend_svg' in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_loop_whose_locus_cannot_be_traced_has_no_locus_figure(monkeypatch):
    """The locus is traced where its figure is drawn; a loop without one is left out, the others stay."""
    import pidsynth.reports.html as html_module

    traced = html_module.loop_locus

    def only_the_first(problem, gains, loop, factors):
        return traced(problem, gains, loop, factors) if loop == 0 else None

    monkeypatch.setattr(html_module, "loop_locus", only_the_first)  # (forked workers inherit the patch)
    poles = report_context(_stored_result(MIMO_SPEC))["poles"]
    assert [entry["name"] for entry in poles["loop_loci"]] == ["top"]
    assert poles["loop_loci"][0]["svg"].startswith("<svg")
