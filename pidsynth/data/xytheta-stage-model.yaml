# The X-Y-theta flexure stage of the thesis chapter written as equations: the
# same problem as the packaged xytheta-stage.yaml (`pidsynth demo`), with the
# built-in stage replaced by its physics in the `model` language
# (`pidsynth demo --model` runs this spec). Its linearization is the plant of
# pidsynth.plant.xytheta.xytheta_plant with the same parameters, state for
# state (x, x', y, y', theta, theta', then the three amplifier lags).
#
# Three mass-spring-damper axes (two flexure legs on each translation, hence
# the factors 2; k_theta and b_theta are the total torsional values):
#   M x''     + 2 b_x x'         + 2 k_x x         = f_x
#   M y''     + 2 b_y y'         + 2 k_y y         = f_y
#   I theta'' +   b_theta theta' +   k_theta theta = tau
# coupled only through the coil allocation of eqs. 4-4 to 4-6:
#   f_x = k_ux i_x - (sqrt(2)/2) k_utheta i_theta
#   f_y = k_uy i_y + (sqrt(2)/2) k_utheta i_theta
#   tau = k_ux d_x i_x - k_uy d_y i_y + k_utheta d_theta i_theta
# These follow pidsynth.plant.xytheta, not the chapter's slips: the spring term
# of x is 2 k_x (the chapter prints 2 k_k), the theta coil acts through its
# lever d_theta (the chapter's c_2 drops it), and the signs are those of
# eqs. 4-4 to 4-6 (its eqs. 4-10 to 4-12 write + for two of them).
#
# The coil currents i are the commanded currents u through the current
# amplifiers, first-order lags with the time constant tau_a (three extra
# states). The sensors are ideal here (the built-in spec's `sensor: 0 s`); a
# sensor lag is one more state per output, e.g. `x_m: "(x - x_m)/tau_s"` in
# um with the output `x_m`. The computation delay is the model's input_delay.
# The model is linear, so its operating point (zero currents, the stage at
# rest in the centre) only fixes where the deviation variables start.
schema: 1
name: xytheta-stage-model

plant:
  model:
    parameters:
      M: 0.4 kg                  # moving mass
      I: 2.5e-4 kg*m^2           # rotational inertia about the centre
      k_x: 2.0e4 N/m             # x stiffness of one flexure leg
      k_y: 2.2e4 N/m             # y stiffness of one flexure leg
      k_theta: 36 N*m/rad        # torsional stiffness
      b_x: 2.5 N*s/m             # x damping of one flexure leg
      b_y: 2.5 N*s/m             # y damping of one flexure leg
      b_theta: 6e-3 N*m*s/rad    # torsional damping
      k_ux: 3.0 N/A              # coil force constants, 2 N L B: 150 turns, 20 mm, 0.5 T
      k_uy: 3.0 N/A
      k_utheta: 3.0 N/A
      d_x: 2 mm                  # lever arms of the coil forces (2 mm as in the demo, 20 mm by default)
      d_y: 2 mm
      d_theta: 25 mm
      tau_a: 0.1 ms              # current-amplifier time constant, bandwidth about 1.6 kHz
    states:
      x: {unit: m}
      v_x: {unit: m/s}
      y: {unit: m}
      v_y: {unit: m/s}
      theta: {unit: rad}
      omega: {unit: rad/s}
      i_x: {unit: A}             # coil currents behind the amplifiers
      i_y: {unit: A}
      i_theta: {unit: A}
    inputs:                      # commanded coil currents; no actuator range (peak_control limits the steps)
      u_x: {unit: A}
      u_y: {unit: A}
      u_theta: {unit: A}
    outputs:
      x: {expression: x, unit: um}
      y: {expression: y, unit: um}
      theta: {expression: theta, unit: mrad}
    equations:
      x: "v_x"
      v_x: "(-2*k_x*x - 2*b_x*v_x + k_ux*i_x - sqrt(2)/2*k_utheta*i_theta)/M"
      y: "v_y"
      v_y: "(-2*k_y*y - 2*b_y*v_y + k_uy*i_y + sqrt(2)/2*k_utheta*i_theta)/M"
      theta: "omega"
      omega: "(-k_theta*theta - b_theta*omega + k_ux*d_x*i_x - k_uy*d_y*i_y + k_utheta*d_theta*i_theta)/I"
      i_x: "(u_x - i_x)/tau_a"
      i_y: "(u_y - i_y)/tau_a"
      i_theta: "(u_theta - i_theta)/tau_a"
    operating_point:
      inputs: {u_x: 0 A, u_y: 0 A, u_theta: 0 A}
    input_delay: 0.1 ms          # half a sample of computation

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
