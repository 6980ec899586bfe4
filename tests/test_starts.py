"""Start points: stabilized within the gain bounds the NLP will clip them into."""

from __future__ import annotations

import control
import numpy as np
import pytest

from pidsynth.constraints.time_domain import Overshoot
from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.plant.lti import Plant
from pidsynth.problem import (
    LoopConfig,
    Objective,
    Problem,
    Scenario,
    SolverOptions,
)
from pidsynth.synthesis.starts import StartPoint, stabilize_start

FOPDT = Plant.from_tf([1.0], [1.0, 1.0], delay=1.0)


def _problem(bounds):
    return Problem(
        plant=FOPDT,
        loops=(LoopConfig("y", 0, 0, "pi", bounds=bounds),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(Overshoot(0.2),),
        objective=Objective(),
        horizon=20.0,
        dt=0.05,
        solver=SolverOptions(),
    )


def _spectral_radius(gains: PIDGains, dt: float) -> float:
    """Independently: the PI's Tustin recurrence on the ZOH plant with 20 samples of dead time (python-control)."""
    rec = discretize_pid(gains, dt)
    g = control.sample_system(control.tf([1.0], [1.0, 1.0]), dt, "zoh") * control.tf([1], [1] + [0] * 20, dt)
    loop = control.feedback(control.tf(list(rec.by), list(rec.a), dt) * g, 1)
    return float(np.max(np.abs(loop.poles())))


@pytest.mark.parametrize(
    ("bounds", "kp", "ki"),
    [
        ({"kp": (0.05, 0.3)}, 1.9, 0.3),  # above the kp bound (stable at kp 1.9 too, with little room)
        ({"ki": (0.4, 0.6)}, 0.3, 0.05),  # below the ki bound
    ],
)
def test_a_start_outside_the_bounds_is_clipped_into_them_and_stable(bounds, kp, ki):
    problem = _problem(bounds)
    start = stabilize_start(problem, StartPoint("rule", (PIDGains(kp=kp, ki=ki),), ()))
    assert start is not None
    g = start.gains[0]
    for name, (low, high) in bounds.items():
        assert low <= getattr(g, name) <= high
    assert _spectral_radius(g, problem.dt) < 1
    assert any(note.startswith("clipped into the gain bounds: y") for note in start.notes)


def test_no_stable_start_within_bounds_that_exclude_stability():
    """e^-s/(s+1) has no stable PI with ki >= 2 (python-control: the best spectral radius over kp is above 1)."""
    dt = 0.05
    best = min(_spectral_radius(PIDGains(kp=kp, ki=2.0), dt) for kp in np.linspace(0.0, 2.5, 126))
    assert best > 1
    problem = _problem({"ki": (2.0, 5.0)})
    assert stabilize_start(problem, StartPoint("rule", (PIDGains(kp=0.35, ki=0.29),), ())) is None


def test_a_start_within_its_bounds_keeps_its_gains():
    problem = _problem({"ki": (0.1, 1.0)})
    given = StartPoint("rule", (PIDGains(kp=0.35, ki=0.29),), ("note",))
    assert stabilize_start(problem, given) is given


def test_a_bound_that_excludes_the_needed_sign_drops_the_start():
    """-e^-s/(s+1) needs kp < 0; 'kp: [0, 5]' leaves no start (it used to divide by a clipped kp of 0)."""
    plant = Plant.from_tf([-1.0], [1.0, 1.0], delay=1.0)
    problem = Problem(
        plant=plant,
        loops=(LoopConfig("y", 0, 0, "pid", bounds={"kp": (0.0, 5.0)}),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(Overshoot(0.2),),
        objective=Objective(),
        horizon=20.0,
        dt=0.05,
        solver=SolverOptions(),
    )
    given = StartPoint("rule", (PIDGains(kp=-0.4, ki=-0.3, kd=-0.1, tf=0.025),), ())
    assert stabilize_start(problem, given) is None


def test_the_conformed_gains_are_the_ones_returned():
    """A stable start whose gains the loop's filter rule changes comes back conformed (what was checked)."""
    problem = Problem(
        plant=FOPDT,
        loops=(LoopConfig("y", 0, 0, "pid", filter_ratio=10.0),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(Overshoot(0.2),),
        objective=Objective(),
        horizon=20.0,
        dt=0.05,
        solver=SolverOptions(),
    )
    given = StartPoint("rule", (PIDGains(kp=0.4, ki=0.3, kd=0.1, tf=0.5),), ())  # N = 0.5, not 10
    start = stabilize_start(problem, given)
    assert start is not None
    g = start.gains[0]
    assert g.kd / (g.kp * g.tf) == pytest.approx(10.0, rel=1e-12)


def test_the_detuning_note_gives_the_factors_the_gains_show():
    """kp 3 is beyond the ultimate gain; halved to 1.5 it is clipped back to its bound 2 (a factor 2/3, not 1/2)."""
    problem = _problem({"kp": (2.0, 5.0)})
    assert _spectral_radius(PIDGains(kp=3.0, ki=0.3), problem.dt) > 1
    start = stabilize_start(problem, StartPoint("rule", (PIDGains(kp=3.0, ki=0.3),), ()))
    assert start is not None and _spectral_radius(start.gains[0], problem.dt) < 1
    g = start.gains[0]
    f = g.kp / 3.0
    assert f"y x{f:.3g} (ki x{(g.ki / 0.3) / f:.3g})" in start.notes[-1]
    assert f == pytest.approx(2.0 / 3.0)


def _channel_ms(problem, loop, gains) -> float:
    """Independently: Ms of the loop on the diagonal channel, the ZOH as a dt/2 delay (python-control's
    frequency response of the channel's state space, times the delays and the filtered PID)."""
    channel = problem.plant.subsystem(loop.output, loop.input)
    w = np.logspace(0, np.log10(np.pi / problem.dt), 20_000)
    sys = control.ss(channel.A, channel.B, channel.C, channel.D)
    g = np.squeeze(sys(1j * w)) * np.exp(-1j * w * (channel.input_delay[0] + channel.output_delay[0] + problem.dt / 2))
    s = 1j * w
    c = gains.kp + gains.ki / s + gains.kd * s / (gains.tf * s + 1)
    return float(np.max(1.0 / np.abs(1.0 + g * c)))


def test_pole_placement_on_the_stage_keeps_each_channel_loop_robust():
    """The second-order model of a stage axis leaves out the amplifier lag, the computation delay and the
    ZOH: placed at 3 wn, the x loop alone has Ms about 5 and theta's about 680. The bandwidth is lowered
    until Ms <= 2 on the full channel, or to the floor 10/horizon (noted either way)."""
    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import load_spec, packaged_spec_path
    from pidsynth.synthesis.starts import PLACEMENT_MS, pole_placement_gains

    problem = problem_from_spec(load_spec(packaged_spec_path()))
    for loop in problem.loops:
        gains, note = pole_placement_gains(problem, loop)
        assert "lowered from" in note or "none reached" in note, note
        w = float(note.split("pole placement at ")[1].split(" rad/s")[0])
        ms = _channel_ms(problem, loop, gains)
        if "none reached" in note:
            assert w * 0.8 < 10.0 / problem.horizon <= w / 0.8**13  # somewhere on the way down to the floor
            assert ms < 2.5, loop.name
        else:
            assert ms <= PLACEMENT_MS * 1.01, loop.name  # (the start's own grid is coarser than this one)
            # one step less would not have been enough: at w / 0.8 the loop is past the limit
            from pidsynth.synthesis.starts import _placed_gains, _second_order_model

            b0, a1, a0 = _second_order_model(problem.plant.subsystem(loop.output, loop.input))
            assert _channel_ms(problem, loop, _placed_gains(loop, b0, a1, a0, w / 0.8)) > PLACEMENT_MS * 0.99


@pytest.mark.parametrize(
    ("expression", "structure", "dt", "horizon"),
    [
        ("(1-s)/(s+1)^2", "pi", 0.05, 20.0),  # at the placed 3 rad/s |S| < 1 everywhere, yet the loop is unstable
        ("1/(s*(s+1))", "pi", 0.05, 30.0),
        ("1/((s^2+0.1*s+1)*(0.1*s+1))", "pid", 0.05, 30.0),
    ],
)
def test_pole_placement_on_siso_plants_is_stable_and_within_its_peak(expression, structure, dt, horizon):
    """Independently with python-control: the exported recurrence on the ZOH plant is stable, and the
    peak of |S| with the ZOH as a dt/2 delay is at most 2."""
    from pidsynth.plant.expression import parse_plant
    from pidsynth.synthesis.starts import PLACEMENT_MS, pole_placement_gains

    plant = parse_plant(expression)
    problem = Problem(
        plant=plant,
        loops=(LoopConfig("y", 0, 0, structure),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(),
        objective=Objective(),
        horizon=horizon,
        dt=dt,
    )
    gains, note = pole_placement_gains(problem, problem.loops[0])
    assert "lowered from" in note, note
    num, den = (np.ravel(v) for v in plant.tf()[:2])
    rec = discretize_pid(gains, dt)
    loop = control.sample_system(control.tf(num, den), dt, "zoh") * control.tf(list(rec.by), list(rec.a), dt)
    assert np.all(np.abs(control.poles(control.feedback(loop, 1))) < 1.0)
    w = np.logspace(-3, np.log10(np.pi / dt), 20_000)
    s = 1j * w
    g = np.squeeze(control.tf(num, den)(s)) * np.exp(-s * dt / 2)
    c = gains.kp + gains.ki / s + gains.kd * s / (gains.tf * s + 1)
    assert float(np.max(1.0 / np.abs(1.0 + g * c))) <= PLACEMENT_MS * 1.01
