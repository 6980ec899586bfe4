"""Tests of pidsynth.synthesis.start_search: the starts the NLP is solved from beyond the rules."""

from __future__ import annotations

import dataclasses
import os

import pytest
from problem_cases import FOPDT
from problem_cases import fopdt_siso as _siso

from pidsynth.analysis.closedloop import discrete_closed_loop
from pidsynth.constraints.frequency_domain import SensitivityPeak
from pidsynth.constraints.time_domain import Overshoot
from pidsynth.controller.discretize import discretize_pid
from pidsynth.problem import LoopConfig


def test_random_starts_are_stable_closed_loops():
    """Perturbations of a start near the stability boundary are detuned until stable (or dropped)."""
    from pidsynth.controller.gains import PIDGains
    from pidsynth.synthesis.nlp.solver import SynthesisNLP
    from pidsynth.synthesis.start_search import random_starts
    from pidsynth.synthesis.starts import StartPoint

    problem = _siso((Overshoot(0.05),))
    # G = e^-s/(s+1) has Ku ~ 2.26: a PI at kp = 1.9 is stable with little room
    base = StartPoint("near-boundary", (PIDGains(kp=1.9, ki=0.3),), ())
    rec = discretize_pid(base.gains[0], problem.dt)
    plant = FOPDT.discretize(problem.dt)
    assert discrete_closed_loop(plant, [rec], problem.pairing).spectral_radius() < 1
    nlp = SynthesisNLP(problem, list(base.gains))
    starts = random_starts(problem, nlp, base, 12)
    assert starts
    for st in starts:
        recs = [discretize_pid(g, problem.dt) for g in st.gains]
        assert discrete_closed_loop(plant, recs, problem.pairing).spectral_radius() < 1, st
    # the base is close enough to the boundary that some perturbations needed detuning
    assert any("detuned" in note for st in starts for note in st.notes)
    assert [st.name for st in starts] == [f"random-{k + 1}" for k in range(len(starts))]


def test_random_starts_are_numbered_among_the_kept_ones(monkeypatch):
    """A dropped perturbation (no stable detuning) leaves no gap in the random-k names."""
    import pidsynth.synthesis.start_search as synth_module
    from pidsynth.controller.gains import PIDGains
    from pidsynth.synthesis.nlp.solver import SynthesisNLP
    from pidsynth.synthesis.starts import StartPoint

    problem = _siso((Overshoot(0.05),))
    base = StartPoint("base", (PIDGains(kp=0.3, ki=0.3),), ())
    calls = []

    def every_other(problem, start):
        calls.append(start)
        return start if len(calls) % 2 else None

    monkeypatch.setattr(synth_module, "stabilize_start", every_other)
    starts = synth_module.random_starts(problem, SynthesisNLP(problem, list(base.gains)), base, 6)
    assert len(calls) == 6
    assert [st.name for st in starts] == ["random-1", "random-2", "random-3"]


@pytest.mark.parametrize("workers", ["1", "2"])
@pytest.mark.parametrize("bounds", [None, {"kp": (0.0, 0.3)}])
def test_starts_stabilized_in_workers_equal_those_stabilized_here_and_leave_their_poles(monkeypatch, workers, bounds):
    """The forked stabilization gives the same starts; the poles it found need no computing again here.

    With a bound on kp the gains checked for stability are clipped, the rule's own are not: both kinds
    of poles must be kept (the baselines' verification asks for the rule's own).
    """
    from pidsynth import workers as workers_module
    from pidsynth.synthesis import start_search as synthesis_module
    from pidsynth.synthesis.starts import classical_starts, stabilize_start
    from pidsynth.verification import simulate

    monkeypatch.setenv("PIDSYNTH_WORKERS", workers)
    monkeypatch.setattr(synthesis_module, "_IN_WORKERS_AFTER", -1.0)  # (in workers from the first start)
    forked: list[int] = []
    fork = workers_module._fork
    monkeypatch.setattr(workers_module, "_fork", lambda: forked.append(1) or fork())
    may_fork = workers_module.worker_count() > 1  # (not beside another thread left by an earlier test)
    problem = dataclasses.replace(
        _siso((Overshoot(0.05), SensitivityPeak(1.4)), structure="pid", rules=None),
        loops=(LoopConfig("y", 0, 0, "pid", **({"bounds": bounds} if bounds else {})),),
    )
    starts = classical_starts(problem)
    calls: list[int] = []
    stable = synthesis_module.stabilized_starts(problem, starts, meanwhile=lambda: calls.append(os.getpid()))
    assert calls == [os.getpid()]
    assert bool(forked) == may_fork
    computed: list[int] = []
    found = simulate._closed_loop_poles
    monkeypatch.setattr(simulate, "_closed_loop_poles", lambda *a: computed.append(1) or found(*a))
    for st in [*starts[1:], *stable[1:]]:
        simulate.closed_loop_poles(problem, list(st.gains))
    assert computed == []
    monkeypatch.setattr(simulate, "_closed_loop_poles", found)
    expected = [st for st in (stabilize_start(problem, s) for s in starts) if st is not None]
    assert [(st.name, st.gains, st.notes) for st in stable] == [(st.name, st.gains, st.notes) for st in expected]


@pytest.mark.parametrize("stable_only", [True, False])
def test_starts_detuned_in_workers_equal_those_detuned_here(monkeypatch, stable_only):
    from pidsynth import workers as workers_module
    from pidsynth.synthesis import start_search
    from pidsynth.synthesis.nlp.solver import SynthesisNLP
    from pidsynth.synthesis.starts import classical_starts, stabilize_start

    problem = _siso((Overshoot(0.02), SensitivityPeak(1.3)), structure="pid", rules=None)
    starts = [st for st in (stabilize_start(problem, s) for s in classical_starts(problem)) if st is not None]
    nlp = SynthesisNLP(problem, list(starts[0].gains), elastic=True)
    monkeypatch.setattr(start_search, "_IN_WORKERS_AFTER", float("inf"))
    here = start_search.feasible_starts(problem, nlp, starts, stable_only=stable_only)
    assert len(here) >= 2  # (several starts need detuning: the comparison means something)
    forked: list[int] = []
    fork = workers_module._fork
    monkeypatch.setattr(workers_module, "_fork", lambda: forked.append(1) or fork())
    monkeypatch.setattr(start_search, "_IN_WORKERS_AFTER", -1.0)  # (in workers from the first start)
    beside = start_search.feasible_starts(problem, nlp, starts, stable_only=stable_only)
    assert bool(forked) == (workers_module.worker_count() > 1)
    assert [(st.name, st.gains, st.notes) for st in beside] == [(st.name, st.gains, st.notes) for st in here]
