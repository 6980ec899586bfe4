"""Dense-grid refinement: the frequencies a refinement round adds to the NLP grid."""

from __future__ import annotations

import control
import numpy as np
from problem_cases import fopdt_siso

from pidsynth.constraints.frequency_domain import PhaseMargin
from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.synthesis.refinement import peak_frequencies
from pidsynth.verification.robust import verify_gains


def test_grid_refinement_adds_the_crossover_of_a_failed_phase_margin():
    """A phase margin is measured at the gain crossover, not at the sensitivity peak: the refinement must
    add that frequency. The crossover comes from python-control's margin() on the exported loop."""
    problem = fopdt_siso((PhaseMargin(np.radians(70.0)),))
    gains = [PIDGains(kp=0.9, ki=0.6)]
    verdict, ev = verify_gains(problem, gains)
    assert not verdict.met
    g = control.sample_system(control.tf([1.0], [1.0, 1.0]), problem.dt, "zoh") * control.tf(
        [1], [1] + [0] * 20, problem.dt
    )  # 1 s = 20 samples of dead time
    rec = discretize_pid(gains[0], problem.dt, problem.method)
    _, pm, _, wc = control.margin(g * control.tf(list(rec.by), list(rec.a), problem.dt))
    assert pm < 70.0
    extra = peak_frequencies(problem, ev, verdict)
    # the crossover itself is among the added points (with neighbours 0.1 % apart); the verifier and
    # margin() agree on it to 1e-4 (tests/test_requirements.py)
    assert np.min(np.abs(extra - wc)) / wc < 1e-4
