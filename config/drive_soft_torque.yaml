# A drive law for the drive_controller node (`drill-twin live --drive config/drive_soft_torque.yaml`,
# or `ros2 run drill_twin drive_controller --ros-args -p drive_file:=config/drive_soft_torque.yaml`).
# The mapping of drive_law_from_dict (drill_twin/control/laws.py); SI units.
law: soft_torque          # a torque law of control.laws.TORQUE_LAWS (impedance_matching is batch only)
period: 0.002             # control period [s]; moved to a whole number of wave steps (1.989 ms)
limits: {tau_min: -60.0e+3, tau_max: 60.0e+3, speed_max: 60.0}   # [N m, N m, rad/s]
tuning: {Kp_factor: 4.0, f_t: first_mode}   # f_t at the two-inertia first mode of the string
setpoint: 14.42           # driller's set-point [rad/s] (or a schedule mapping)
