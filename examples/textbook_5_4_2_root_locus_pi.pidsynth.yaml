# The textbook chapter's example 5.4.2: root-locus design of a PI
# controller for G(s) = 5/(s+1) aiming at <= 5 % overshoot and a 5 % settling
# time <= 1 s. The gains below are the exact design, the one that
# `pidsynth tune "5/(s+1)" --rule rootlocus --structure pi --overshoot 5
# --settling-time 1 --band 5` computes: zeta = 0.6901, wn = 4.3472, dominant
# poles s_d = -3 +- 3.146j, locus gain K = 5; the closed loop
# s^2 + (1 + 5 kp) s + 5 ki = (s + 3)^2 + 3.146^2 gives kp = 1 and
# ki = wn^2/5 = 3.7795 (PI zero at -3.7795). The textbook's own values,
# kp = 0.946 and ki = 3.4056, were read off its locus plot (K = 4.73, with the
# dominant poles rounded to -3 +- 3j); they put the poles at -2.865 +- 2.97j,
# not at s_d. The textbook itself admits the classic method is approximate:
# the PI zero is not in the second-order formulas, so the closed loop
# overshoots about 15.2 %; its 5 % settling time, 0.998 s, just meets 1 s.
# This file therefore FAILS the overshoot item of
# `pytest --pidsynth-mode check` on purpose.
schema: 1
name: textbook-5.4.2

plant:
  transfer_function: {num: [5], den: [1, 1]}

controller:
  loops:
    - {output: 0, structure: pi, gains: {kp: 1.0, ki: 3.779548990}}

scenarios:
  - {name: step, size: 1}

horizon: 5 s

requirements:
  - {type: overshoot, limit: 5 %}
  - {type: settling_time, limit: 1 s, band: 5 %}
