# The textbook chapter's example 5.4.1: root-locus design of a P
# controller for G(s) = 5/(s(s+1)) with damping ratio 0.707. The design point
# s = -0.5 +/- 0.5j needs K = 0.5, i.e. kp = 0.1; the closed loop
# 0.5/(s^2 + s + 0.5) overshoots exp(-pi) = 4.3 % and settles (2 %) in about
# 8.5 s. `pytest --pidsynth-mode check` confirms both limits below hold.
schema: 1
name: textbook-5.4.1

plant:
  transfer_function: {num: [5], den: [1, 1, 0]}

# no sample_time: a continuous-time design, as in the textbook
controller:
  loops:
    - {output: 0, structure: p, gains: {kp: 0.1}}

scenarios:
  - {name: step, size: 1}

horizon: 15 s

requirements:
  - {type: overshoot, limit: 5 %}
  - {type: settling_time, limit: 10 s, band: 2 %}
