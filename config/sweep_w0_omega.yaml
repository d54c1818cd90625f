# The operating map: weight on bit W0 x top-drive speed Omega0, for M2 at alpha = 1 and for M1,
# each point an ensemble of 4 slightly perturbed 100 s runs from the paper's initial state.
#   drill-twin sweep config/sweep_w0_omega.yaml --out out/sweep_w0_omega      (2 x 80 points x 4
#   runs = 640 runs of 100 s; see the README for the wall time)
# The maps overlay the stick-slip boundary and the linear stability boundary of the nominal state
# (the axial regenerative chatter root of model/stability.py: Re s = 0 at Omega0 = 29 rad/s for
# nb = 4, whatever W0). W0 stops at 210 kN: at high W0 and low speed the stuck bit advances
# metres per second into the rock (M2 from 200 kN at Omega0 <= 8 rad/s, M1 from 220 kN), where the
# model has left its range; those corner cells are outliers in the ROP and MSE maps.
name: W0 x Omega0
description: >-
  Weight on bit x top-drive speed for M2 (alpha = 1) and M1 (printed C), 4 runs per point of
  100 s from the paper state, metrics over t > 50 s.
axes:
  W0: {start: 140.0e+3, stop: 210.0e+3, num: 8}   # [N]; > sigma1 a l nb = 130.6 kN (nb = 4)
  Omega0: {start: 4.0, stop: 40.0, num: 10}       # [rad/s] (38 .. 382 rpm)
cases:
  M2 alpha=1: {model: M2, alpha: 1.0}
  M1: {model: M1}
maps: [Omega0, W0]
runs: 4
perturbation: 1.0e-6
duration: 100.0
settle_time: 50.0
start: paper
sample_period: 0.01
