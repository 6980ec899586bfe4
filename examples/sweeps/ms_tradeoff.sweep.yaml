# The IAE against robustness trade-off of a PI loop on an FOPDT process:
# `pidsynth sweep examples/sweeps/ms_tradeoff.sweep.yaml --out ms-sweep`
# writes ms-sweep/sweep.csv and ms-sweep/sweep.html (IAE against the verified
# Ms, the AMIGO rule on the same axes). Re-running resumes.
schema: 1
name: ms-tradeoff
base: fopdt_pi.pidsynth.yaml
sweep:
  requirements.ms.limit: [1.3, 1.4, 1.5, 1.6, 1.8, 2.0]
mode: grid
