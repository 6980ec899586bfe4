# The X–Y–θ flexure stage of the thesis chapter with its documented
# default parameters (see pidsynth.plant.xytheta.XYThetaParameters): three
# lightly damped axes near 50, 53 and 60 Hz, coupled through the coil
# allocation of eqs. 4-4 to 4-6. `pidsynth demo` runs this spec.
schema: 1
name: xytheta-stage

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
    - {name: x, output: x, input: u_x, structure: pid, derivative_filter: {ratio: 10}, setpoint_weights: {b: 1, c: 0}}
    - {name: y, output: y, input: u_y, structure: pid, derivative_filter: {ratio: 10}, setpoint_weights: {b: 1, c: 0}}
    - {name: theta, output: theta, input: u_theta, structure: pid, derivative_filter: {ratio: 10}, setpoint_weights: {b: 1, c: 0}}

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
  rules: all
  multistart: 0

outputs:
  export: [json, c, st, python]
  report: true

solver:
  max_iterations: 1000
