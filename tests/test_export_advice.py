"""Sample-time advice against python-control's margins of the continuous and the ZOH-sampled loop."""

from __future__ import annotations

import control
import numpy as np
import pytest

from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.export.advice import sample_time_advice
from pidsynth.plant.lti import Plant
from pidsynth.problem import LoopConfig, Objective, Problem, Scenario

pytestmark = pytest.mark.filterwarnings("ignore:stability_margins:UserWarning")

DEN = [1.0, 3.0, 3.0, 1.0]  # 1/(s+1)^3
GAINS = PIDGains(kp=1.0, ki=0.5)


def _problem(dt):
    return Problem(
        plant=Plant.from_tf([1.0], DEN),
        loops=(LoopConfig("y", 0, 0, "pi"),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(),
        objective=Objective(),
        horizon=40.0,
        dt=dt,
    )


def _control_margins(dt):
    g = control.tf([1.0], DEN)
    c = control.tf([GAINS.kp, GAINS.ki], [1.0, 0.0])
    _, pm_c, _, wc = control.margin(g * c)[:4]
    rec = discretize_pid(GAINS, dt, "tustin")
    ld = control.sample_system(g, dt, "zoh") * control.tf(list(rec.by), list(rec.a), dt)
    pm_d = control.margin(ld)[1]
    return pm_c, pm_d, wc


@pytest.mark.parametrize("dt", [0.05, 0.4, 1.5])
def test_margins_and_crossover_match_python_control(dt):
    pm_c, pm_d, wc = _control_margins(dt)
    (adv,) = sample_time_advice(_problem(dt), [GAINS]).loops
    assert adv.crossover == pytest.approx(wc, rel=1e-5)
    assert adv.phase_margin_continuous == pytest.approx(pm_c, abs=1e-3)
    assert adv.phase_margin_sampled == pytest.approx(pm_d, abs=1e-3)
    assert adv.degradation == pytest.approx(pm_c - pm_d, abs=2e-3)
    assert adv.recommended_dt == pytest.approx(0.2 / wc, rel=1e-5)


def test_warning_only_when_too_slow():
    _, _, wc = _control_margins(0.05)
    fast = sample_time_advice(_problem(0.3 / wc), [GAINS])
    slow = sample_time_advice(_problem(0.8 / wc), [GAINS])
    assert fast.warnings == ()
    (warning,) = slow.warnings
    assert "too slow" in warning and "sample at" in warning
    # the sampled loop loses phase, roughly the hold's wc*dt/2 (Astrom & Wittenmark)
    lost = slow.loops[0].degradation
    assert lost > 0 and abs(lost - np.degrees(0.4)) < 0.5 * np.degrees(0.4)
    assert "recommended <=" in slow.describe()


def test_continuous_problem_refused():
    with pytest.raises(ValueError, match="no sample time"):
        sample_time_advice(_problem(None), [GAINS])
