# A process with dead time under a sampled PI controller: the FOPDT plant
# G(s) = 2 e^{-0.2 s}/(s+1) of the textbook chapter's example 5.3.1, with the SIMC PI rule
# of Skogestad (2003, J. Process Control 13:291) at tau_c = L = 0.2 s:
# kp = T/(K (tau_c + L)) = 1.25, Ti = min(T, 4 (tau_c + L)) = 1 s, so ki = 1.25.
# For tau_c = L the rule is known for PM about 61 deg and GM about 3 (10 dB);
# the requirements below hold with the 10 ms controller (Tustin).
# `pidsynth run` on this file (synthesize mode) retunes it, e.g. for a new delay.
schema: 1
name: delay-process

plant:
  fopdt: {K: 2, T: 1 s, L: 0.2 s}

sample_time: 10 ms

controller:
  method: tustin
  loops:
    - {output: 0, structure: pi, gains: {kp: 1.25, ki: 1.25}}

scenarios:
  - {name: step, size: 1}

horizon: 6 s

requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: overshoot, limit: 10 %}
  - {type: settling_time, limit: 2 s, band: 2 %}
  - {type: gain_margin, limit: 6 dB}
  - {type: phase_margin, limit: 45 deg}
  - {type: ms, limit: 1.8}
