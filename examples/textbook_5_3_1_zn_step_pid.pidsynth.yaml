# The textbook chapter's example 5.3.1 (corrected values): Ziegler-Nichols
# step-response PID for G(s) = 2 e^{-0.2 s}/(s+1): kp = 1.2 T/(K L) = 3.0,
# Ti = 2L = 0.4 s, Td = L/2 = 0.1 s, i.e. ki = 7.5 and kd = 0.3 (the text
# prints kp = 1.2, forgetting its own division by K), derivative filter N = 10.
# Sampled at 10 ms (Tustin). Ziegler-Nichols aims at quarter-amplitude decay:
# stable but aggressive, so only loose limits hold (overshoot about 94 %,
# gain margin about 2.4 dB, phase margin about 37 deg).
schema: 1
name: textbook-5.3.1

plant:
  expression: "2*exp(-0.2*s)/(s+1)"

sample_time: 10 ms

controller:
  loops:
    - {output: 0, structure: pid, derivative_filter: {ratio: 10}, gains: {kp: 3.0, ki: 7.5, kd: 0.3}}

scenarios:
  - {name: step, size: 1}

horizon: 6 s

requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: overshoot, limit: 100 %}
  - {type: gain_margin, limit: 2 dB}
  - {type: phase_margin, limit: 30 deg}
