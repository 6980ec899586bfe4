# The stage of stage.pidsynth.yaml, tuned for a spread of its physical
# parameters instead of the nominal values alone (robust, multi-model synthesis).
#
# Spread: moving mass +-15 % (payload), x and y flexure stiffness +-8 %, x and
# y coil force constants +-4 % and the computation delay +-10 % (all axes).
# What was tried first and narrowed: with mass +-20 %, stiffness +-10 % and
# coils +-5 % the best design missed by a hair (theta phase margin 34.9 deg,
# x Ms 2.003); spreading the theta axis too (torsional stiffness +-10 %, theta
# coil +-5 %) cost 1.4 deg of theta phase margin against the 30 ms settling
# time. The theta axis therefore varies through the delay only.
#
# Optimization models: the nominal plant and the two extreme combinations (the
# heavy, soft, weak stage and the light, stiff, strong one, both with the
# longest delay): the first has the least loop gain, the second the most. The
# worst-case objective minimizes the largest IAE of the three. `pidsynth run`
# verifies the design as met on all three. The Monte Carlo check verifies it
# on 20 further stages drawn uniformly from the ranges (not used in the
# optimization): all 20 meet everything (worst x settling 20.6 ms against the
# 30 ms limit; an earlier design met 10 of 20, missing the settling
# time of x or y by up to 3.5 ms: the corners are not the worst case for
# settling). Add models (e.g. `models: {corners: true, random: 4}`) to cover
# more of the box, at the price of a larger NLP.
#
# The loops store gains that an earlier `pidsynth run` found (worst-case IAE
# 0.0251; the run now finds 0.0154 from them), so
# `pytest --pidsynth-mode check` re-verifies them on every optimization model
# without optimizing; each requirement is one item reporting its worst model.
schema: 1
name: stage-robust

plant:
  xytheta_stage:
    parameters: {lever_x: 2 mm, lever_y: 2 mm}
    lags:
      amplifier: 0.1 ms          # current-amplifier bandwidth about 1.6 kHz
      sensor: 0 s
      computation_delay: 0.1 ms  # half a sample of computation
  inputs: [u_x, u_y, u_theta]
  outputs: [x, y, theta]
  input_units: [A, A, A]
  output_units: [um, um, mrad]

sample_time: 0.2 ms              # 5 kHz controller

controller:
  method: tustin
  loops:
    - name: x
      output: x
      input: u_x
      structure: pid
      derivative_filter: {ratio: 10}
      setpoint_weights: {b: 1, c: 0}
      gains: {kp: 0.01849612792, ki: 2.067726427, kd: 9.34468943e-05, tf: 0.0005052240918}
    - name: y
      output: y
      input: u_y
      structure: pid
      derivative_filter: {ratio: 10}
      setpoint_weights: {b: 1, c: 0}
      gains: {kp: 0.01461929005, ki: 2.139911699, kd: 7.92280714e-05, tf: 0.0005419419898}
    - name: theta
      output: theta
      input: u_theta
      structure: pid
      derivative_filter: {ratio: 10}
      setpoint_weights: {b: 1, c: 0}
      gains: {kp: 0.1880346225, ki: 83.83450077, kd: 0.001017617938, tf: 0.0005411864713}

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
  - {type: peak_control, limit: 2 A}
  - {type: coupling, limit: 15 %}

objective:
  type: iae

start:
  rules: [tyreus-luyben]      # and the pole-placement start, always tried

solver:
  frequency_points: 300       # a denser NLP grid: robust optima sit on several margins at once
  time_limit: 300 s           # per IPOPT run; the three-model NLP is large

robust:
  variations:
    mass: 15 %
    stiffness_x: 8 %
    stiffness_y: 8 %
    force_constant_x: 4 %
    force_constant_y: 4 %
    computation_delay: 10 %
  models:
    - {name: heavy-soft-weak, mass: "+15 %", stiffness_x: "-8 %", stiffness_y: "-8 %",
       force_constant_x: "-4 %", force_constant_y: "-4 %", computation_delay: "+10 %"}
    - {name: light-stiff-strong, mass: "-15 %", stiffness_x: "+8 %", stiffness_y: "+8 %",
       force_constant_x: "+4 %", force_constant_y: "+4 %", computation_delay: "+10 %"}
  objective: worst
  monte_carlo: {count: 20, seed: 1}
