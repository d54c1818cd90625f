# Controller schedule: 120 rpm, then a step down to 80 rpm at t = 60 s (weight on bit: the sim's W0).
# Run: controller --ros-args -p use_sim_time:=true -p schedule_file:=config/schedule_step.yaml
description: 120 rpm, step to 80 rpm at t = 60 s
top_drive_speed:          # [rad/s]; keys ending in _rpm are in rpm
  initial_rpm: 120.0
  segments:
    - step: {at: 60.0, to_rpm: 80.0}
