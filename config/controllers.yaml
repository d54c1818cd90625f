# `drill-twin controllers` (drill_twin/controllers.py): each surface control law on each scenario,
# in batch with the top drive in the loop. SI units. Every scenario starts from `config` and
# applies its `overrides` (keys of config/paper.yaml); the laws are drive_law_from_dict mappings
# (drill_twin/control/laws.py) plus a `name`; `law: ideal` is the imposed speed (the paper's drive).
# A scenario's `drive` mapping is merged into every law on it (e.g. Z_p). Z_p defaults to the
# model's pipe impedance J1 sqrt(G rho alpha): sqrt(alpha) times the real pipe's at alpha < 1.

config: paper.yaml      # base parameter file, relative to this file
duration: 60.0          # simulated time of every run [s] (--duration overrides it)
settle_time: 20.0       # metrics over t > settle_time [s]
start: paper            # initial state: paper ((17)-(19)) | nominal
runs: 4                 # perturbed runs per scenario and law (an ensemble: the runs are chaotic)
perturbation: 1.0e-6    # run i starts with the bit speed perturbed by (i + 1) x this [-]
control_period: 2.0e-3  # target control period [s]; characteristics: the nearest whole number of wave steps
limits: {tau_min: -60.0e+3, tau_max: 60.0e+3, speed_max: 60.0}   # motor limits [N m, N m, rad/s] (a braking drive)

scenarios:
  - name: M1_series
    overrides: {model: M1, M1_stiffness: series}
    text: M1, series stiffness (stick-slip in the first torsional mode, 0.45 Hz)
  - name: M2_alpha0.05
    overrides: {model: M2, alpha: 0.05}
    drive: {Z_p: 298.5722555193111}   # the laws tuned for the real pipe (alpha = 1), as on M1
    text: M2 at alpha = 0.05 (stick-slip in the first torsional mode), laws tuned for the real pipe
  - name: M2_alpha0.05_Z
    overrides: {model: M2, alpha: 0.05}
    text: M2 at alpha = 0.05, laws tuned for the model's pipe impedance sqrt(alpha) Z_p = 66.8 N m s/rad
  - name: M2_alpha1.00
    overrides: {model: M2, alpha: 1.0}
    text: the paper's M2 at alpha = 1, nb = 4 (stick-slip on the fifth mode, 6.1 Hz)

laws:
  - {name: ideal, law: ideal}
  - {name: stiff_pi, law: stiff_pi}
  - {name: soft_torque, law: soft_torque}
  - {name: soft_torque_tuned, law: soft_torque, tuning: {f_t: first_mode}}
  - {name: z_torque, law: z_torque}
  - {name: impedance_matching, law: impedance_matching}
