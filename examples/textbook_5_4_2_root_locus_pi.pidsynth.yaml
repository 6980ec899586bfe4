# The textbook chapter's example 5.4.2: root-locus design of a PI
# controller for G(s) = 5/(s+1) aiming at <= 5 % overshoot and a 5 % settling
# time <= 1 s. The corrected design is kp = 0.946, ki = 3.4056; the textbook
# itself admits the classic method is approximate: the closed loop overshoots
# about 14.8 %, and its 5 % settling time is about 1.05 s. This file therefore
# FAILS both items of `pytest --pidsynth-mode check` on purpose.
schema: 1
name: textbook-5.4.2

plant:
  transfer_function: {num: [5], den: [1, 1]}

controller:
  loops:
    - {output: 0, structure: pi, gains: {kp: 0.946, ki: 3.4056}}

scenarios:
  - {name: step, size: 1}

horizon: 5 s

requirements:
  - {type: overshoot, limit: 5 %}
  - {type: settling_time, limit: 1 s, band: 5 %}
