# How the minimum-IAE PI design and its Ms change when the process dead time
# is uncertain: 8 seeded random dead times between 0.6 s and 1.4 s, each
# with two Ms limits (the same 8 draws for both, as mode random draws every
# key together). `pidsynth sweep examples/sweeps/delay_spread.sweep.yaml
# --out delay-sweep --workers 2`
schema: 1
name: delay-spread
base: fopdt_pi.pidsynth.yaml
sweep:
  plant.fopdt.L: {range: [0.6 s, 1.4 s]}
  requirements.ms.limit: [1.4, 1.8]
mode: {random: {samples: 8, seed: 7}}
report:
  pareto:
    - [objective, ms]
