"""``pidsynth.plots`` figures and ``SynthesisResult._repr_html_``.

One real synthesis (the FOPDT example, a few seconds) and two designs verified from given
gains (the X–Y–θ stage's stored gains, a detuned PI on the FOPDT plant) without optimizing.
The margins drawn are checked against python-control's ``margin`` on the same loop, a
Padé-free rational model: the sampled loop of a plant whose dead time is a whole number of samples.
"""

from __future__ import annotations

import math
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from pidsynth import PIDGains, SynthesisResult, plots
from pidsynth.errors import NotApplicableError
from pidsynth.pipeline import problem_from_spec, run_spec
from pidsynth.spec import load_spec
from pidsynth.synthesis.result import SolverReport, SynthesisStatus
from pidsynth.verification.robust import verify_gains

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def verified(name: str, gains: list[PIDGains] | None = None) -> SynthesisResult:
    """A result for the example's stored (or the given) gains, verified without optimizing."""
    problem = problem_from_spec(load_spec(EXAMPLES / f"{name}.pidsynth.yaml"))
    chosen = list(gains if gains is not None else problem.start_gains)
    verdict, evaluation = verify_gains(problem, chosen)
    solver = SolverReport("given", 0, 0.0, 0.0, "given", (), ())
    return SynthesisResult(
        problem, SynthesisStatus.from_verdict(verdict), tuple(chosen), verdict, solver, (), (), evaluation
    )


@pytest.fixture(scope="module")
def fopdt():
    return run_spec(load_spec(EXAMPLES / "delay_process.pidsynth.yaml"))


@pytest.fixture(scope="module")
def stage():
    return verified("stage")


# ------------------------------------------------------------------------------ step responses
def test_step_responses_of_a_siso_design(fopdt):
    fig = plots.step_responses(fopdt)
    assert isinstance(fig, Figure)
    ax_y, ax_u = fig.axes
    # the output and the dashed target; the one actuator command
    assert len(ax_y.lines) == 2 and len(ax_u.lines) == 1
    t, y = ax_y.lines[0].get_data()
    response = fopdt.evaluation.responses["step"]
    np.testing.assert_array_equal(t, response.t)
    np.testing.assert_array_equal(y, response.y[0])  # the verified response, not the solver's samples
    assert ax_y.lines[1].get_ydata()[0] == 1.0  # the target of the unit step


def test_step_responses_of_the_stage(stage):
    fig = plots.step_responses(stage)
    assert len(fig.axes) == 2 * 3  # three scenarios, outputs and commands
    for ax_y, ax_u in zip(fig.axes[0::2], fig.axes[1::2]):
        assert len(ax_y.lines) == 3 + 1 and len(ax_u.lines) == 3
    one = plots.step_responses(stage, scenario="step-theta")
    assert len(one.axes) == 2 and one.axes[0].get_title() == "step-theta: outputs"
    labels = [line.get_label() for line in one.axes[0].lines]
    assert labels == ["x [um]", "y [um]", "theta [mrad]", "target theta"]


def test_unknown_scenario_suggests_the_nearest(stage):
    with pytest.raises(NotApplicableError, match=r"did you mean 'step-x'\?"):
        plots.step_responses(stage, scenario="step-xx")


# ------------------------------------------------------------------------------ bode
def test_bode_marks_the_margins_the_verifier_measured(fopdt):
    fig = plots.bode(fopdt)
    ax_mag, ax_phase = fig.axes
    # |L| with the 0 dB line and the gain-margin segment; arg L with -180 deg and the phase-margin segment
    assert len(ax_mag.lines) == 3 and len(ax_phase.lines) == 3
    verified_gm = next(r for r in fopdt.verdict.requirements if r.name == "gain_margin").measured
    verified_pm = next(r for r in fopdt.verdict.requirements if r.name == "phase_margin").measured
    gm_x, gm_y = ax_mag.lines[2].get_data()
    assert gm_x[0] == gm_x[1]
    assert -gm_y[0] == pytest.approx(20 * math.log10(verified_gm), rel=1e-6)
    pm_x, pm_y = ax_phase.lines[2].get_data()
    assert pm_y[0] == -180.0 and pm_y[1] + 180.0 == pytest.approx(math.degrees(verified_pm), rel=1e-6)
    # the phase curve passes through the end of the segment at the gain crossover
    w, phase = ax_phase.lines[0].get_data()
    assert np.interp(math.log(pm_x[0]), np.log(w), phase) == pytest.approx(pm_y[1], abs=0.5)


def test_bode_margins_match_python_control():
    # G = 2 e^{-0.2 s}/(s + 1) sampled at 10 ms: the dead time is 20 whole samples, so the
    # sampled loop is rational and python-control's margin() applies to it exactly
    import control

    result = verified("delay_process")
    C = result.controller("y").to_control()
    G = control.c2d(control.tf([2.0], [1.0, 1.0]), 0.01, "zoh") * control.tf([1.0], [1.0] + [0.0] * 20, 0.01)
    gm, pm, _wpc, _wgc = control.margin(C * G)
    ax_mag, ax_phase = plots.bode(result).axes
    assert -ax_mag.lines[2].get_ydata()[0] == pytest.approx(20 * math.log10(gm), rel=1e-4)
    assert ax_phase.lines[2].get_ydata()[1] + 180.0 == pytest.approx(pm, rel=1e-4)


def test_bode_of_one_loop_of_the_stage(stage):
    assert len(plots.bode(stage).axes) == 2 * 3
    fig = plots.bode(stage, loop="theta")
    assert len(fig.axes) == 2 and fig.axes[0].get_title().startswith("theta\nGM ")
    assert len(plots.bode(stage, loop=1).axes) == 2
    with pytest.raises(NotApplicableError, match="did you mean 'theta'"):
        plots.bode(stage, loop="tehta")


# ------------------------------------------------------------------------------ sensitivities
def test_sensitivities_with_the_ms_limit(fopdt):
    fig = plots.sensitivities(fopdt)
    (ax,) = fig.axes
    # |S|, |T| and the dashed Ms limit of the spec (ms <= 1.8)
    assert len(ax.lines) == 3
    assert ax.lines[2].get_ydata()[0] == pytest.approx(20 * math.log10(1.8))
    s_db = ax.lines[0].get_ydata()
    t_db = ax.lines[1].get_ydata()
    S = fopdt.evaluation.sensitivity[0]
    np.testing.assert_allclose(s_db, 20 * np.log10(np.abs(S)))
    np.testing.assert_allclose(t_db, 20 * np.log10(np.abs(1 - S)))
    ms = next(r for r in fopdt.verdict.requirements if r.name == "ms").measured
    assert f"Ms {ms:.3g}" in ax.lines[0].get_label()


def test_sensitivities_of_the_stage(stage):
    fig = plots.sensitivities(stage)
    assert [ax.get_title() for ax in fig.axes] == ["x", "y", "theta"]
    # the stage spec has an ms limit for every loop
    assert all(len(ax.lines) == 3 for ax in fig.axes)


def test_figures_leave_pyplot_alone(fopdt):
    script = (
        "import sys\n"
        "import pidsynth\n"
        "assert 'matplotlib' not in sys.modules, 'importing pidsynth loads matplotlib'\n"
        "import pidsynth.plots\n"
        "assert 'matplotlib' not in sys.modules, 'importing pidsynth.plots loads matplotlib'\n"
    )
    subprocess.run([sys.executable, "-c", script], check=True)
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    plots.step_responses(fopdt)
    plots.bode(fopdt)
    plots.sensitivities(fopdt)
    assert plt.get_fignums() == before  # no figure registered with pyplot


# ------------------------------------------------------------------------------ _repr_html_
def test_repr_html_of_a_met_design(fopdt):
    html = fopdt._repr_html_()
    assert fopdt.met and ">met<" in html
    assert "delay-process" in html
    g = fopdt.gains[0]
    assert ">y<" in html and ">PI<" in html  # the loop's name and structure
    assert f"{g.kp:.6g}" in html and f"{g.ki:.6g}" in html
    assert html.count("<svg") == 1 and "<title>" in html
    assert "http" not in html and "<link" not in html and "<script" not in html
    assert "failing requirements" not in html
    assert ET.fromstring(html).tag == "div"  # one well-formed element, the SVG inside it


def test_repr_html_names_the_failing_requirements():
    # three times the SIMC gains: far too aggressive for the dead time
    result = verified("delay_process", [PIDGains(kp=3.75, ki=3.75)])
    html = result._repr_html_()
    failed = [r for r in result.verdict.failed() if r.hard]
    assert failed and not result.met
    assert "not met" in html and "failing requirements" in html
    for r in failed:
        assert f"<li>{r.name}" in html
    assert html.count("<svg") == 1 and "http" not in html


def test_repr_html_of_a_mimo_design(stage):
    html = stage._repr_html_()
    for lp, g in zip(stage.problem.loops, stage.gains):
        assert f">{lp.name}<" in html and f"{g.kp:.6g}" in html and f"{g.kd:.6g}" in html
    assert "sampled every 0.0002 s (tustin)" in html
    assert html.count("<svg") == 1 and "http" not in html
