# The robustness-constrained load-disturbance problem of process control
# (Åström & Hägglund, Advanced PID Control, ISA 2006, ch. 7): minimize the IAE
# of a unit load step at the plant input (setpoint zero) subject to Ms <= 1.4,
# for the FOPDT process e^{-s}/(1+s) (member G1 with T = 1 s of the AMIGO test
# batch) under a sampled PI controller (100 ms, Tustin).
#
# The stored gains are the minimum-IAE design of
#   pidsynth.synthesis.load_disturbance.tune_load_disturbance(plant, dt=0.1, horizon=40)
# verified: IAE about 2.82 s, Ms about 1.400. For comparison the AMIGO PI rule
# (kp about 0.245, ki about 0.243 on the identified model) gives Ms about 1.26 and an IAE about 4.1;
# for a controller with integral action the integrated error of this scenario is 1/ki.
# `pytest --pidsynth-mode check` re-verifies the stored gains; `pidsynth run`
# retunes them with the NLP from the classical rules.
schema: 1
name: load-disturbance-fopdt

plant:
  fopdt: {K: 1, T: 1 s, L: 1 s}

sample_time: 100 ms

controller:
  method: tustin
  loops:
    - {output: 0, structure: pi, gains: {kp: 0.346, ki: 0.3547}}

scenarios:
  - {name: load, type: load_step, input: 0, size: 1}

horizon: 40 s

objective:
  type: iae
  scenarios: [load]

requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: ms, limit: 1.4}
