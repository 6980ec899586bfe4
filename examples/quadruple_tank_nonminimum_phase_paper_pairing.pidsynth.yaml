# The quadruple tank at its non-minimum-phase point P+ (K. H. Johansson, IEEE
# Trans. Control Systems Technology 8(3), 456-465, 2000) with the paper's own
# pairing, y1 <- v1 and y2 <- v2, and its decentralized PI settings, as
# commonly cited, stored as the loops' gains: (K1, Ti1) = (1.5, 110 s) and
# (K2, Ti2) = (-0.12, 220 s), kp = K and ki = K/Ti. pidsynth compares them as
# the baseline "stored" and starts from them.
#
# The steady-state RGA of this pairing is negative (lambda11 = -0.64): closing
# one loop flips the sign of the other's gain, hence the paper's negative K2.
# `pidsynth analyze` rules the pairing out and ranks the crossed one first.
# Everything else is examples/quadruple_tank_nonminimum_phase.pidsynth.yaml,
# which pairs off-diagonal. On this pairing the paper's settings miss the
# MIMO Ms limit (total IAE about 1440 V s); the optimum meets every
# requirement, on the linearization and on the equations, at about 1450 V s,
# while the crossed pairing reaches about 377 V s: the pairing matters more
# than the tuning here.
schema: 1
name: quadruple-tank-nonminimum-phase-paper-pairing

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
    - {name: level1, output: y1, input: v1, structure: pi, gains: {kp: 1.5, ki: 0.0136364}}
    - {name: level2, output: y2, input: v2, structure: pi, gains: {kp: -0.12, ki: -0.000545455}}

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
