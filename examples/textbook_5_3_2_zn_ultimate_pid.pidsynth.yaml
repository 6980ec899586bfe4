# The textbook chapter's example 5.3.2 (corrected values): Ziegler-Nichols
# ultimate-gain PID for G(s) = 1/(s (0.1 s + 1)(0.2 s + 1)). Ku = 15 at
# wu = sqrt(50) rad/s, Tu = 2 pi/wu = 0.8886 s, so kp = 0.6 Ku = 9,
# Ti = Tu/2 = 0.4443 s, Td = Tu/8 = 0.1111 s: ki = kp/Ti = 20.26, kd = kp Td = 1.0,
# derivative filter N = 10. Stable, but with the typical Ziegler-Nichols
# overshoot of about 60 % and a phase margin near 24 deg.
schema: 1
name: textbook-5.3.2

plant:
  transfer_function: {num: [1], den: [0.02, 0.3, 1, 0]}

controller:
  loops:
    - {output: 0, structure: pid, derivative_filter: {ratio: 10}, gains: {kp: 9, ki: 20.26, kd: 1.0}}

scenarios:
  - {name: step, size: 1}

horizon: 5 s

requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: overshoot, limit: 70 %}
  - {type: phase_margin, limit: 20 deg}
  - {type: gain_margin, limit: 12 dB}
