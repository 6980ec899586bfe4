# The minimum-phase quadruple tank of quadruple_tank_minimum_phase.pidsynth.yaml
# (K. H. Johansson, IEEE Trans. Control Systems Technology 8(3), 456-465,
# 2000; the equations are explained there), tuned for a spread of two of its
# physical parameters instead of the nominal values alone: the outlet area a1
# of tank 1 (a worn or fouled hole) and the gain k1 of pump 1, each +-10 %.
#
# Every model is the model section below with the varied values written in,
# trimmed and linearized again. The operating point gives the pump voltages,
# so they stay at 3 V and the levels move: a1 - 10 % raises h1 from 12.3 to
# 15.1 cm (h1 goes with 1/a1^2), k1 + 10 % raises h4 and with it h1. Each
# model is linearized at its own equilibrium. (An operating point given by
# outputs would keep the levels and move the pump voltages instead.)
#
# Optimization models: the nominal and the 4 corners; the worst-case objective
# minimizes the largest IAE of the five, and every requirement must hold on
# each. `pidsynth run` verifies the design as met on all five (worst IAE
# 28.3 V s, at a1 - 10 %, k1 - 10 %; 26.9 V s on the nominal) and the Monte
# Carlo check meets every requirement on 20 of 20 further tanks drawn from the
# ranges. The nominal-only design of quadruple_tank_minimum_phase misses the
# 10 % overshoot of level 2 on both corners with k1 + 10 % (10.1 %) and on 4
# of the 20 Monte Carlo tanks.
schema: 1
name: quadruple-tank-robust

plant:
  model:
    parameters:
      A1: 28 cm^2
      A2: 32 cm^2
      A3: 28 cm^2
      A4: 32 cm^2
      a1: 0.071 cm^2
      a2: 0.057 cm^2
      a3: 0.071 cm^2
      a4: 0.057 cm^2
      kc: 0.50 V/cm
      g: 981 cm/s^2
      k1: 3.33 cm^3/(V*s)
      k2: 3.35 cm^3/(V*s)
      gamma1: 0.70
      gamma2: 0.60
    states:
      h1: {unit: cm, guess: 12.4, limits: [0, 20]}
      h2: {unit: cm, guess: 12.7, limits: [0, 20]}
      h3: {unit: cm, guess: 1.8, limits: [0, 20]}
      h4: {unit: cm, guess: 1.4, limits: [0, 20]}
    inputs:
      v1: {unit: V, limits: [0, 10]}
      v2: {unit: V, limits: [0, 10]}
    outputs:
      y1: {expression: kc*h1, unit: V}
      y2: {expression: kc*h2, unit: V}
    equations:
      h1: "-a1/A1*sqrt(2*g*h1) + a3/A1*sqrt(2*g*h3) + gamma1*k1/A1*v1"
      h2: "-a2/A2*sqrt(2*g*h2) + a4/A2*sqrt(2*g*h4) + gamma2*k2/A2*v2"
      h3: "-a3/A3*sqrt(2*g*h3) + (1 - gamma2)*k2/A3*v2"
      h4: "-a4/A4*sqrt(2*g*h4) + (1 - gamma1)*k1/A4*v1"
    operating_point:
      inputs: {v1: 3.0 V, v2: 3.0 V}

sample_time: 1 s

controller:
  method: tustin
  loops:
    - {name: level1, output: y1, input: v1, structure: pi}
    - {name: level2, output: y2, input: v2, structure: pi}

scenarios:
  - {name: step-y1, loop: level1, size: 1}
  - {name: step-y2, loop: level2, size: 1}

horizon: 400 s

requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: ms, limit: 1.6}
  - {type: mimo_ms, limit: 2.0}
  - {type: overshoot, limit: 10 %}
  - {type: peak_control, limit: 3, inputs: [v1, v2]}

objective:
  type: iae

robust:
  variations:
    a1: 10 %                     # outlet area of tank 1: 0.0639 to 0.0781 cm^2
    k1: 10 %                     # pump 1: 3.0 to 3.66 cm^3/(V s)
  models: {corners: true}        # the nominal plus 2^2 corners
  objective: worst
  monte_carlo: {count: 20, seed: 1}
