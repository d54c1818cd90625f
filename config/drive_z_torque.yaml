# Z-Torque for the drive_controller node (`drill-twin live --drive config/drive_z_torque.yaml`).
# The mapping of drive_law_from_dict (drill_twin/control/laws.py), NORCE's default tuning; SI units.
law: z_torque
period: 0.002             # control period [s]; moved to a whole number of wave steps (1.989 ms)
limits: {tau_min: -60.0e+3, tau_max: 60.0e+3, speed_max: 60.0}   # [N m, N m, rad/s]
tuning: {k: 0.25, high_pass: 20.0, low_pass: 0.005}
sensors: {seed: 1, theta_dot: {noise: 0.01}}   # encoder noise [rad/s] (the law's own sensors)
