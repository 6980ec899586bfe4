# The quadruple-tank process in its minimum-phase setting P-: K. H. Johansson,
# "The quadruple-tank process: a multivariable laboratory process with an
# adjustable zero", IEEE Trans. Control Systems Technology 8(3), 456-465, 2000.
#
# Two pumps (voltages v1, v2) fill four tanks; pump 1 sends the fraction
# gamma1 of its flow to tank 1 and the rest to tank 4, pump 2 sends gamma2 to
# tank 2 and the rest to tank 3; the upper tanks 3 and 4 drain into the lower
# tanks 1 and 2 through holes (Torricelli: outflow a*sqrt(2*g*h)). The level
# sensors measure the lower tanks, y = kc*h. With gamma1 + gamma2 = 1.3 > 1 the
# linearization's transmission zeros are in the left half plane (about -0.060
# and -0.017 rad/s) and the steady-state RGA is lambda11 = gamma1*gamma2 /
# (gamma1 + gamma2 - 1) = 1.4: the diagonal pairing y1 <- v1, y2 <- v2 is the
# right one (`pidsynth analyze` on this file shows it).
#
# pidsynth designs for the linearization at the operating point, in deviation
# variables: the loops' inputs and outputs are v - v0 and y - y0. With the
# paper's pump voltages v0 = (3, 3) V the equilibrium of these parameters is
# h0 = (12.26, 12.78, 1.63, 1.41) cm; the paper rounds it to (12.4, 12.7, 1.8,
# 1.4) cm, which the guesses below use.
#
# The paper's manually tuned decentralized PI controllers, as commonly cited
# (K1, Ti1) = (3.0, 30 s) and (K2, Ti2) = (2.7, 40 s), in V per V of level
# signal (kp = K, ki = K/Ti), are stored as the loops' gains: the run starts
# from them too and compares them with the optimum as the baseline "stored".
# A step of 1 V on a level signal is 2 cm of level; peak_control keeps the
# pump voltages within 3 V of the operating point, so inside [0, 6] V. The
# optimum meets every requirement on the linearization and on the nonlinear
# equations (pidsynth simulates them again with the deployed recurrence), with
# a total IAE of about 27 V s.
schema: 1
name: quadruple-tank-minimum-phase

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
      k1: 3.33 cm^3/(V*s)
      k2: 3.35 cm^3/(V*s)
      gamma1: 0.70
      gamma2: 0.60
    states:
      h1: {unit: cm, guess: 12.4, limits: [0, 20]}
      h2: {unit: cm, guess: 12.7, limits: [0, 20]}
      h3: {unit: cm, guess: 1.8, limits: [0, 20]}
      h4: {unit: cm, guess: 1.4, limits: [0, 20]}
    inputs:
      v1: {unit: V, limits: [0, 10]}
      v2: {unit: V, limits: [0, 10]}
    outputs:
      y1: {expression: kc*h1, unit: V}
      y2: {expression: kc*h2, unit: V}
    equations:
      h1: "-a1/A1*sqrt(2*g*h1) + a3/A1*sqrt(2*g*h3) + gamma1*k1/A1*v1"
      h2: "-a2/A2*sqrt(2*g*h2) + a4/A2*sqrt(2*g*h4) + gamma2*k2/A2*v2"
      h3: "-a3/A3*sqrt(2*g*h3) + (1 - gamma2)*k2/A3*v2"
      h4: "-a4/A4*sqrt(2*g*h4) + (1 - gamma1)*k1/A4*v1"
    operating_point:
      inputs: {v1: 3.0 V, v2: 3.0 V}

sample_time: 1 s

controller:
  method: tustin
  loops:
    - {name: level1, output: y1, input: v1, structure: pi, gains: {kp: 3.0, ki: 0.1}}
    - {name: level2, output: y2, input: v2, structure: pi, gains: {kp: 2.7, ki: 0.0675}}

scenarios:
  - {name: step-y1, loop: level1, size: 1}
  - {name: step-y2, loop: level2, size: 1}

horizon: 400 s

requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: ms, limit: 1.6}
  - {type: mimo_ms, limit: 2.0}
  - {type: overshoot, limit: 10 %}
  # Without it the optimum overshoots level 2 by 9.8 % on the linearization and by 10.2 % on the
  # equations (the nonlinear verification fails it): a damped complementary sensitivity keeps both
  # within 10 %.
  - {type: mt, limit: 1.05}
  - {type: peak_control, limit: 3, inputs: [v1, v2]}

objective:
  type: iae
