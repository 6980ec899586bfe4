"""The compromise of an infeasible spec: relaxable limits moved as little as possible, the rest kept."""

from __future__ import annotations

import math

import numpy as np
import pytest
from problem_cases import fopdt_siso

from pidsynth.constraints.frequency_domain import PhaseMargin, SensitivityPeak
from pidsynth.constraints.time_domain import Overshoot, SettlingTime
from pidsynth.pipeline import problem_from_spec
from pidsynth.results import summary_text
from pidsynth.spec import load_spec, packaged_spec_path
from pidsynth.synthesis import synthesize as synthesize_module
from pidsynth.synthesis.nlp.solver import SynthesisNLP
from pidsynth.synthesis.starts import classical_starts, stabilize_start
from pidsynth.synthesis.synthesize import synthesize


def _stage(tmp_path, overshoot: str, settling: str):
    """The packaged demo stage with other overshoot and settling limits."""
    text = (
        packaged_spec_path()
        .read_text()
        .replace("{type: overshoot, limit: 5 %}", f"{{type: overshoot, limit: {overshoot}}}")
        .replace(
            "{type: settling_time, limit: 30 ms, band: 2 %}", f"{{type: settling_time, limit: {settling}, band: 2 %}}"
        )
    )
    assert f"limit: {overshoot}" in text and f"limit: {settling}" in text
    spec = tmp_path / "stage.yaml"
    spec.write_text(text)
    return problem_from_spec(load_spec(spec))


# ---------------------------------------------------------------------- misses in their own units
def test_a_miss_is_said_in_the_requirements_own_unit():
    assert SettlingTime(1.5e-3).describe_miss(3.9e-3) == "misses it by 2.4 ms"
    assert Overshoot(0.01).describe_miss(0.033) == "misses it by 2.3 % points"
    assert PhaseMargin(math.radians(35.0)).describe_miss(math.radians(31.8)) == "misses it by 3.2 deg"
    assert SensitivityPeak(2.0).describe_miss(2.25) == "misses it by 0.25"
    assert SettlingTime(1.5e-3).describe_miss(1.0e-3) == ""  # met: no miss
    assert "horizon" in SettlingTime(1.5e-3).describe_miss(math.inf)


def test_relaxation_scale_is_the_limit_with_a_floor(tmp_path):
    problem = _stage(tmp_path, "0 %", "1.5 ms")
    assert SettlingTime(1.5e-3).relaxation_scale(problem) == pytest.approx(1.5e-3)
    assert Overshoot(0.0).relaxation_scale(problem) == pytest.approx(0.01)  # a 0 % limit still has a unit
    assert SettlingTime(0.0).relaxation_scale(problem) == pytest.approx(problem.step)


def test_compromise_rows_at_the_specs_limits_are_the_specs_rows(tmp_path):
    """With no limit moved, the compromise NLP's rows are the elastic NLP's, row for row."""
    problem = _stage(tmp_path, "1 %", "1.5 ms")
    start = stabilize_start(problem, next(s for s in classical_starts(problem) if s.name == "pole-placement"))
    gains = list(start.gains)
    elastic = SynthesisNLP(problem, gains, elastic=True)
    relaxed = SynthesisNLP(problem, gains, compromise=True)
    theta = elastic.scaling.theta(gains)
    assert relaxed.ng == elastic.ng and relaxed.nslack == elastic.nslack
    moved = [k for k, scale in enumerate(relaxed.relaxation_scales) if scale > 0]
    assert {relaxed.blocks[k].requirement.kind for k in moved} == {"overshoot", "settling_time"}
    np.testing.assert_allclose(relaxed._rows_at(theta), elastic._rows_at(theta), atol=1e-12)
    # a looser settling limit never makes a row larger, and moving it by 10 limits frees the early samples
    settling = next(k for k in moved if relaxed.blocks[k].requirement.kind == "settling_time")
    slack = np.zeros(relaxed.nslack)
    slack[relaxed._row_slack[relaxed.blocks[settling].start]] = 10.0
    block = slice(relaxed.blocks[settling].start, relaxed.blocks[settling].stop)
    before, after = relaxed._rows_at(theta)[block], relaxed._rows_at(theta, slack)[block]
    assert np.all(after <= np.maximum(before, 0.0) + 1e-12)
    t = np.arange(problem.samples) * problem.step
    late = t[t >= 1.5e-3 - 1e-12]
    early = np.concatenate([late, late]) < 1.5e-3 * 11 - 5 * problem.step - 1e-12  # before the onset of the limit
    assert np.all(after[early] < 0)


# ---------------------------------------------------------------------- solved beside the other starts
def _conflict():
    """No overshoot and 2 % settling within 1.5 s behind a dead time of 1 s: no PI meets both."""
    return fopdt_siso((Overshoot(0.0), SettlingTime(1.5, band=0.02)))


def _first_start(problem):
    start = stabilize_start(problem, next(s for s in classical_starts(problem) if s.name == "chr-setpoint-0"))
    return start, SynthesisNLP(problem, list(start.gains), elastic=True)


def test_compromise_solved_beside_the_other_starts_is_the_one_solved_after_them(monkeypatch):
    """With workers, the first start's task solves the compromise once its optimum misses a movable limit.

    The result is the same as the compromise solved after every start (one worker), and with workers
    no second round of solves is needed for it.
    """
    from pidsynth import workers as workers_module

    monkeypatch.setenv("PIDSYNTH_WORKERS", "2")
    if workers_module.worker_count() == 1:
        pytest.skip("this process cannot fork (another thread, e.g. Dask's, is running)")
    rounds: list[int] = []
    solve_starts = synthesize_module._solve_starts
    monkeypatch.setattr(synthesize_module, "_solve_starts", lambda *a, **k: rounds.append(1) or solve_starts(*a, **k))
    result = synthesize(_conflict())
    assert result.status == "not_met" and result.verdict.stable and result.solver.compromise
    assert len(rounds) == 1  # (the compromise came back with the first start's solve)
    monkeypatch.setenv("PIDSYNTH_WORKERS", "1")
    after = synthesize(_conflict())
    assert len(rounds) == 3  # (one worker: the starts, then the compromise in a round of its own)
    assert result.gains == after.gains
    assert result.solver.iterations == after.solver.iterations
    assert [(r.name, r.measured) for r in result.verdict.requirements] == [
        (r.name, r.measured) for r in after.verdict.requirements
    ]


@pytest.mark.parametrize(
    ("requirements", "in_worker", "guessed"),
    [
        ((Overshoot(0.0), SettlingTime(1.5, band=0.02)), True, True),  # misses a movable limit, in a worker
        ((Overshoot(0.0), SettlingTime(1.5, band=0.02)), False, False),  # the same in order here: no guess
        ((Overshoot(0.3),), True, False),  # met: nothing to compromise on
    ],
)
def test_a_start_guesses_the_compromise_only_in_a_worker_and_only_when_it_misses(
    monkeypatch, requirements, in_worker, guessed
):
    problem = fopdt_siso(requirements)
    start, nlp = _first_start(problem)
    made: list[SynthesisNLP] = []

    def make():
        made.append(synthesize_module.compromise_nlp(problem, start, nlp))
        return made[-1]

    monkeypatch.setattr(synthesize_module, "in_worker", lambda: in_worker)
    out = synthesize_module._solve_start(problem, nlp, start, math.inf, make)
    assert out.solved is not None
    assert bool(made) == guessed and (out.compromise is not None) == guessed
    if guessed:
        # the guess is the compromise the caller would solve itself, from the same start
        assert out.compromise is not None and out.compromise.solved is not None
        here = synthesize_module._solve_start(
            problem, synthesize_module.compromise_nlp(problem, start, nlp), start, math.inf
        )
        assert here.solved is not None
        assert out.compromise.solved[0].gains == here.solved[0].gains


def test_a_guess_that_fails_keeps_the_starts_own_optimum(monkeypatch):
    problem = _conflict()
    start, nlp = _first_start(problem)

    def broken():
        raise KeyError("no compromise NLP today")

    monkeypatch.setattr(synthesize_module, "in_worker", lambda: True)
    out = synthesize_module._solve_start(problem, nlp, start, math.inf, broken)
    assert out.solved is not None and not out.solved[1].met
    assert out.compromise is None  # (the caller solves it again should it need it)


# ---------------------------------------------------------------------- the stage asked too much
@pytest.mark.slow
def test_stage_compromise_keeps_what_can_be_kept_and_says_what_it_misses(tmp_path):
    """Overshoot <= 1 % and 2 % settling <= 1.5 ms on the demo stage: impossible together with its margins.

    The compromise keeps every requirement that does not move (margins, Ms, peak control,
    coupling: the demo meets all of them), settles every axis (the elastic solve alone
    left them unsettled), and says by how much, in ms, each settling time misses.
    """
    problem = _stage(tmp_path, "1 %", "1.5 ms")
    result = synthesize(problem)
    assert result.status == "not_met" and result.verdict.stable
    assert result.solver.compromise
    for r in result.verdict.requirements:
        if not r.requirement.relaxable:
            assert r.met, (r.name, r.loop, r.measured)
    settling = [r for r in result.verdict.requirements if r.name == "settling_time"]
    assert len(settling) == 3
    for r in settling:
        assert math.isfinite(r.measured) and r.measured < problem.horizon / 2, (r.loop, r.measured)
    failed = [r for r in result.verdict.requirements if not r.met]
    assert failed and all(r.requirement.relaxable for r in failed)
    assert {f"{r.name}[{r.loop}]" for r in failed} <= set(result.solver.conflicting)
    text = summary_text(result)
    for r in failed:
        # the miss in the summary, from the verified value and the limit (ms for a time, % points for overshoot)
        if r.name == "settling_time":
            miss = f"misses it by {(r.measured - r.limit) * 1e3:.3g} ms"
        else:
            miss = f"misses it by {(r.measured - r.limit) * 100:.3g} % points"
        assert f"{r.name} ({r.loop} / {r.scenario})" in text and miss in text, miss
