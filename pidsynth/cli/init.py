"""``pidsynth init``: write a commented starter spec that validates and runs.

Registered on :data:`pidsynth.cli.common.app` by :mod:`pidsynth.cli`.
"""

from __future__ import annotations

import enum
from pathlib import Path
from typing import Annotated

import typer

from pidsynth.cli.common import EXIT_BAD_INPUT, handle_errors
from pidsynth.results import write_atomic

DEFAULT_OUT = Path("spec.pidsynth.yaml")


class StarterPlant(enum.StrEnum):
    """The plant a starter spec begins with."""

    FOPDT = "fopdt"
    EXPRESSION = "expression"
    XYTHETA = "xytheta"


_COMMON_HEAD = """\
# pidsynth spec (schema 1). Check it with `pidsynth validate {out}`, tune with
# `pidsynth run {out} --out result/`. Units: write them ("20 ms", "5 %",
# "45 deg", "50 Hz"); bare numbers are SI (s, rad/s, fractions) except phase
# margins (degrees) and step sizes / current limits (the signal's own unit).
# Files named *.pidsynth.yaml are collected by pytest (pidsynth's plugin): add
# `gains` to each loop (or `check: {{result: result/result.json}}`) and every
# requirement becomes a test item that re-verifies the stored controller.
schema: 1
name: {name}
"""

_FOPDT = """
# The plant: a first-order process with dead time, K e^{-L s}/(T s + 1).
plant:
  fopdt: {K: 2, T: 1 s, L: 0.2 s}
  # other forms: expression: "2*exp(-0.2*s)/(s+1)",
  #   transfer_function: {num: [2], den: [1, 1], delay: 0.2 s}

# Controller sample time; remove it for a continuous-time design.
sample_time: 10 ms

controller:
  method: tustin            # discretization: tustin, backward, forward, zoh, matched
  loops:
    - output: 0             # by name or index; the input defaults to the same index
      structure: pi         # p, pi, pd or pid
      # bounds: {kp: [0, 10], ki: [0, 20]}
      # gains: {kp: 1.25, ki: 1.25}   # a stored design for check mode

# Step experiments simulated for the time-domain requirements and the objective.
scenarios:
  - {name: step, size: 1}
  # - {name: load, type: load_step, input: 0, size: 0.5}

horizon: 8 s                # simulated time per scenario

# Hard limits (add `hard: false, weight: 10` for a soft one).
requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: overshoot, limit: 10 %}
  - {type: settling_time, limit: 3 s, band: 2 %}
  - {type: phase_margin, limit: 45 deg}
  - {type: gain_margin, limit: 6 dB}
  - {type: ms, limit: 1.8}

# What the optimizer minimizes among the designs that meet every limit.
objective:
  type: iae                 # iae, itae, ise, itse, effort, max_integral_gain

outputs:
  export: [json]            # also c, st, python
  report: false
"""

_EXPRESSION = """
# The plant as a formula in s (exp(-L*s) is an exact dead time).
plant:
  expression: "4/((0.1*s + 1)*(0.2*s + 1)*(0.5*s + 1))"

# No sample_time: a continuous-time design. Add e.g. `sample_time: 5 ms`.

controller:
  loops:
    - output: 0
      structure: pid
      derivative_filter: {ratio: 10}   # tf = kd/(kp N); or {time_constant: 5 ms}
      # gains: {kp: 2.2, ki: 3.1, kd: 0.31}   # a stored design for check mode

scenarios:
  - {name: step, size: 1}

horizon: 4 s

requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: overshoot, limit: 5 %}
  - {type: settling_time, limit: 1.5 s, band: 2 %}
  - {type: phase_margin, limit: 50 deg}
  - {type: ms, limit: 1.6}

objective:
  type: iae

outputs:
  export: []                # no recurrence without a sample_time; with one: json, c, st, python
  report: false
"""

_XYTHETA = """
# The X-Y-theta flexure stage (three coupled, lightly damped axes). Every
# physical parameter can be overridden, e.g. a heavier payload: mass: 0.6 kg.
plant:
  xytheta_stage:
    parameters: {lever_x: 2 mm, lever_y: 2 mm}
    lags:
      amplifier: 0.1 ms          # current-amplifier bandwidth
      sensor: 0 s
      computation_delay: 0.1 ms
  inputs: [u_x, u_y, u_theta]
  outputs: [x, y, theta]
  input_units: [A, A, A]
  output_units: [um, um, mrad]

sample_time: 0.2 ms              # 5 kHz controller

controller:
  method: tustin
  loops:                          # one PID per axis, tuned together
    - {name: x, output: x, input: u_x, structure: pid, setpoint_weights: {b: 1, c: 0}}
    - {name: y, output: y, input: u_y, structure: pid, setpoint_weights: {b: 1, c: 0}}
    - {name: theta, output: theta, input: u_theta, structure: pid, setpoint_weights: {b: 1, c: 0}}

scenarios:
  - {name: step-x, loop: x, size: 10 um}
  - {name: step-y, loop: y, size: 10 um}
  - {name: step-theta, loop: theta, size: 0.2 mrad}

horizon: 40 ms

requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: overshoot, limit: 5 %}
  - {type: settling_time, limit: 30 ms, band: 2 %}
  - {type: phase_margin, limit: 35 deg}
  - {type: gain_margin, limit: 6 dB}
  - {type: ms, limit: 2.0}
  - {type: peak_control, limit: 2 A}   # in the inputs' unit
  - {type: coupling, limit: 15 %}      # other axes' peak over a step

objective:
  type: iae

solver:
  max_iterations: 1000

outputs:
  export: [json, c]
  report: false
"""

_BODIES = {StarterPlant.FOPDT: _FOPDT, StarterPlant.EXPRESSION: _EXPRESSION, StarterPlant.XYTHETA: _XYTHETA}
_NAMES = {
    StarterPlant.FOPDT: "delay-process",
    StarterPlant.EXPRESSION: "third-order-process",
    StarterPlant.XYTHETA: "xytheta-stage",
}


def starter_spec(plant: StarterPlant | str = StarterPlant.FOPDT, out: str = str(DEFAULT_OUT)) -> str:
    """The text of a commented starter spec for ``plant`` (``fopdt``, ``expression`` or ``xytheta``).

    ``out`` is only quoted in the comments (the commands to run on the file).
    """
    try:
        kind = StarterPlant(plant)
    except ValueError:
        options = ", ".join(p.value for p in StarterPlant)
        raise ValueError(f"expected a starter plant among {options}, found {plant!r}") from None
    return _COMMON_HEAD.format(out=out, name=_NAMES[kind]) + _BODIES[kind]


@handle_errors
def init(
    plant: Annotated[
        StarterPlant, typer.Option("--plant", "-p", help="The plant to start from.", case_sensitive=False)
    ] = StarterPlant.FOPDT,
    out: Annotated[Path, typer.Option("--out", "-o", help="The spec file to write ('-': stdout).")] = DEFAULT_OUT,
    force: Annotated[bool, typer.Option("--force", "-f", help="Overwrite an existing file.")] = False,
) -> None:
    """Write a commented starter spec that validates and runs."""
    if str(out) == "-":
        typer.echo(starter_spec(plant, "spec.pidsynth.yaml"), nl=False)
        return
    if out.exists() and not force:
        typer.echo(f"pidsynth: error: {out} exists; choose another --out or pass --force to overwrite it", err=True)
        raise typer.Exit(EXIT_BAD_INPUT)

    write_atomic(out, starter_spec(plant, str(out)))
    typer.echo(f"wrote {out}; next: pidsynth run {out} --out result", err=True)


__all__ = ["StarterPlant", "init", "starter_spec"]
