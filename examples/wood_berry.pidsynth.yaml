# The Wood-Berry binary distillation column (methanol-water), R. K. Wood and
# M. W. Berry, Chem. Eng. Sci. 28, 1707-1717 (1973): reflux R and steam S
# (lb/min) set the top and bottom compositions XD and XB (mol %), with a dead
# time of its own in every element; the feed flow F (lb/min) is the disturbance.
# Time in the model is in minutes (time_unit); pidsynth works in seconds
# inside, so gains and times in result.json are per second.
#
# Two decentralized PI loops (XD <- R, XB <- S, the pairing the RGA of 2.0
# recommends; `pidsynth analyze` on this file shows it), sampled every minute.
# The baseline to beat is Luyben's biggest-log-modulus tuning (BLT, Ind. Eng.
# Chem. Process Des. Dev. 25, 654-660, 1986), which detunes Ziegler-Nichols
# until L_cm = 2N = 4 dB; it is among the classical baselines as `blt`.
# The optimum meets the same L_cm <= 4 dB with a far lower total IAE.
schema: 1
name: wood-berry

plant:
  transfer_matrix:
    time_unit: min
    elements:
      - ["12.8*exp(-s)/(16.7*s+1)", "-18.9*exp(-3*s)/(21*s+1)"]
      - ["6.6*exp(-7*s)/(10.9*s+1)", "-19.4*exp(-3*s)/(14.4*s+1)"]
  inputs: [R, S]
  outputs: [XD, XB]
  input_units: [lb/min, lb/min]
  output_units: ["mol%", "mol%"]
  disturbances:
    - name: F
      unit: lb/min
      column: ["3.8*exp(-8.1*s)/(14.9*s+1)", "4.9*exp(-3.4*s)/(13.2*s+1)"]

sample_time: 1 min

controller:
  method: tustin
  loops:
    - {name: XD, output: XD, input: R, structure: pi}
    - {name: XB, output: XB, input: S, structure: pi}

scenarios:
  - {name: step-XD, loop: XD, size: 1}
  - {name: step-XB, loop: XB, size: 1}
  - {name: feed, type: disturbance_step, disturbance: F, size: 0.34}

horizon: 150 min

requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: biggest_log_modulus, limit: 4 dB}

objective:
  type: iae
