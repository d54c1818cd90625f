# The paper's alpha from 1 down to 0.01 (M2; the bit carries (1 - alpha) I): 9 values spaced
# geometrically, 4 runs of 100 s each from the paper's initial state, metrics over t > 50 s.
#   drill-twin sweep config/sweep_alpha.yaml --out out/sweep_alpha     (36 runs of 100 s)
# As alpha -> 0, M2 tends to M1 with the series stiffness (drill-twin simulate --model M1
# --set M1_stiffness=series); the plot shows severity, stick fraction, ROP and MSE against alpha.
name: alpha
description: M2 at the paper's operating point, alpha from 1 to 0.01, 4 runs per value.
set:
  model: M2
axes:
  alpha: {start: 1.0, stop: 0.01, num: 9, log: true}
runs: 4
perturbation: 1.0e-6
duration: 100.0
settle_time: 50.0
start: paper
sample_period: 0.01
