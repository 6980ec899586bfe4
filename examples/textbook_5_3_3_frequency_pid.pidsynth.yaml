# The textbook chapter's example 5.3.3: Ziegler-Nichols frequency-domain
# PID for G(s) = 4/((0.1s+1)(0.2s+1)(0.5s+1)). The controller zeros cancel the
# two slowest poles (Ti = 0.7, Td = 0.1429), so L(s) = K/(s(0.1s+1)). The
# printed K = 3.8019 gives PM = 70.3 deg, not the 45-50 deg targeted; the
# corrected range is K = 10.95 to 14.14. Here K = 12.5: kp = K Ti / 4 = 2.1875,
# ki = kp/Ti = 3.125, kd = kp Td = 0.3126 (ideal derivative as in the text).
schema: 1
name: textbook-5.3.3

plant:
  transfer_function: {num: [4], den: [0.01, 0.17, 0.8, 1]}

controller:
  loops:
    - output: 0
      structure: pid
      derivative_filter: {time_constant: 1 us}   # practically the ideal derivative of the text
      gains: {kp: 2.1875, ki: 3.125, kd: 0.3126}

scenarios:
  - {name: step, size: 1}

horizon: 5 s

requirements:
  - {type: phase_margin, limit: 45 deg}
  - {type: overshoot, limit: 25 %}
