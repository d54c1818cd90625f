# The quick check a newcomer runs first (a few seconds on 2 cores, most of it starting workers):
#   drill-twin sweep config/sweep_smoke.yaml            -> out/sweep_smoke/
# 2 x 2 points (weight on bit x top-drive speed) x 2 runs of 10 s of M2 (alpha = 1) from the
# paper's initial state. One point on each side of the linear stability boundary of the nominal
# state (Omega0 = 29 rad/s for nb = 4). See config/sweep_w0_omega.yaml for the full map.
name: smoke
description: 2 x 2 points x 2 runs of 10 s of M2 (alpha = 1), the quick check.
set:
  model: M2
  alpha: 1.0
axes:
  W0: [150.0e+3, 190.0e+3]     # [N]; must exceed sigma1 a l nb = 130.6 kN (nb = 4)
  Omega0: [10.0, 36.0]         # [rad/s]
maps: [Omega0, W0]             # heat-map axes: x, y
runs: 2                        # runs per point, each with its own seed
perturbation: 1.0e-6           # relative perturbation of the initial bit and axial speeds
duration: 10.0                 # simulated time per run [s]
settle_time: 5.0               # metrics over t > 5 s
start: paper                   # paper (17)-(19) | nominal (the exact nominal state)
sample_period: 0.01            # output sampling for the metrics [s]
