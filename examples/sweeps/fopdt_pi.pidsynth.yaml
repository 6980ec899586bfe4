# A small SISO base for sweeps: the FOPDT process K e^{-L s}/(T s + 1) with
# K = 1, T = 1 s, L = 1 s (AMIGO test batch, Astrom & Hagglund 2006) under a
# sampled PI controller. The sweep next to it varies the Ms limit.
schema: 1
name: fopdt-pi
plant:
  fopdt: {K: 1, T: 1 s, L: 1 s}
sample_time: 100 ms
controller:
  loops:
    - {output: 0, structure: pi}
scenarios:
  - {name: step, size: 1}
horizon: 15 s
requirements:
  - {type: ms, limit: 1.4}
start:
  rules: [amigo]
outputs:
  report: false
