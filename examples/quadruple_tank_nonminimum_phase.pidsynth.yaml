# The quadruple-tank process in its non-minimum-phase setting P+: K. H.
# Johansson, "The quadruple-tank process: a multivariable laboratory process
# with an adjustable zero", IEEE Trans. Control Systems Technology 8(3),
# 456-465, 2000 (the equations are explained in
# quadruple_tank_minimum_phase.pidsynth.yaml).
#
# With gamma1 + gamma2 = 0.77 < 1 most of each pump's flow goes to the upper
# tank on the other side: the linearization has a transmission zero in the
# right half plane (about +0.0128 rad/s, the other at -0.056 rad/s), which
# limits every controller's bandwidth to roughly half of it, and the
# steady-state RGA is lambda11 = gamma1*gamma2/(gamma1 + gamma2 - 1) = -0.64.
# A negative relative gain rules out the diagonal pairing (closing the other
# loop flips the sign of a loop's gain), so this spec pairs off-diagonal:
# y1 <- v2 (pump 2 reaches tank 1 through tank 3) and y2 <- v1, whose relative
# gain is 1 - lambda11 = 1.64 (`pidsynth analyze` on this file ranks it first).
#
# The operating point is given by its outputs: the paper's levels h1, h2 =
# 12.6, 13.0 cm, i.e. y = kc*h = (6.3, 6.5) V; pidsynth solves for the pump
# voltages (3.06 and 3.24 V; the paper gives 3.15 V for both) and the upper
# levels (5.0 and 4.7 cm; the paper: 4.8 and 4.9 cm, its rounded values are
# not an exact equilibrium of its parameters). pidsynth designs for the
# linearization there, in deviation variables (v - v0, y - y0).
#
# The paper's decentralized PI controllers, as commonly cited, are for the
# diagonal pairing y1 <- v1, y2 <- v2 and are much slower:
# (K1, Ti1) = (1.5, 110 s), (K2, Ti2) = (-0.12, 220 s), i.e. kp = K, ki = K/Ti:
#   {kp: 1.5, ki: 0.01364} and {kp: -0.12, ki: -0.000545};
# they do not apply to the pairing used here. The requirements are those of the
# minimum-phase spec; the optimum meets them with a total IAE of about 377 V s,
# fourteen times the minimum-phase one: the zero at +0.0128 rad/s keeps both
# loops slow (the horizon is 800 s for that reason).
schema: 1
name: quadruple-tank-nonminimum-phase

plant:
  model:
    parameters:
      A1: 28 cm^2
      A2: 32 cm^2
      A3: 28 cm^2
      A4: 32 cm^2
      a1: 0.071 cm^2
      a2: 0.057 cm^2
      a3: 0.071 cm^2
      a4: 0.057 cm^2
      kc: 0.50 V/cm
      g: 981 cm/s^2
      k1: 3.14 cm^3/(V*s)
      k2: 3.29 cm^3/(V*s)
      gamma1: 0.43
      gamma2: 0.34
    states:
      h1: {unit: cm, guess: 12.6, limits: [0, 20]}
      h2: {unit: cm, guess: 13.0, limits: [0, 20]}
      h3: {unit: cm, guess: 4.8, limits: [0, 20]}
      h4: {unit: cm, guess: 4.9, limits: [0, 20]}
    inputs:
      v1: {unit: V, limits: [0, 10], guess: 3.15}
      v2: {unit: V, limits: [0, 10], guess: 3.15}
    outputs:
      y1: {expression: kc*h1, unit: V}
      y2: {expression: kc*h2, unit: V}
    equations:
      h1: "-a1/A1*sqrt(2*g*h1) + a3/A1*sqrt(2*g*h3) + gamma1*k1/A1*v1"
      h2: "-a2/A2*sqrt(2*g*h2) + a4/A2*sqrt(2*g*h4) + gamma2*k2/A2*v2"
      h3: "-a3/A3*sqrt(2*g*h3) + (1 - gamma2)*k2/A3*v2"
      h4: "-a4/A4*sqrt(2*g*h4) + (1 - gamma1)*k1/A4*v1"
    operating_point:
      outputs: {y1: 6.3, y2: 6.5}

sample_time: 1 s

controller:
  method: tustin
  loops:
    - {name: level1, output: y1, input: v2, structure: pi}
    - {name: level2, output: y2, input: v1, structure: pi}

scenarios:
  - {name: step-y1, loop: level1, size: 1}
  - {name: step-y2, loop: level2, size: 1}

horizon: 800 s

requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: ms, limit: 1.6}
  - {type: mimo_ms, limit: 2.0}
  - {type: overshoot, limit: 10 %}
  - {type: peak_control, limit: 3, inputs: [v1, v2]}

objective:
  type: iae
