# ROS 2 parameter file of the simulator node (the defaults; edit and pass it):
#   sim --ros-args --params-file config/sim_node.yaml
# The model parameters (model, alpha, N1, N2, Omega0, W0, top_drive_speed_max, W0_max) default to
# the values of config_file (config/paper.yaml); set them here or with -p to override.
/**/sim:
  ros__parameters:
    config_file: ''            # '' = config/paper.yaml; read-only (restart to change)
    start: paper               # paper (eqs 17-19) | nominal; applies at the next reset
    real_time_factor: 1.0      # 1 real time, 2 twice as fast, 0 as fast as possible [-]; live
    publish_rate: 100.0        # state topics and /clock per simulated second, 1..1000 [Hz]; live
    duration: 0.0              # stop stepping at this simulated time, 0 = never [s]; live
    command_timeout: 1.0       # warn once when no command arrives for this long [s wall]; live
    max_catch_up: 0.1          # largest backlog caught up without sleeping [s wall]; live
    start_paused: false        # start paused (resume: the pause service with data false)
    stats_period: 1.0          # /diagnostics period [s wall]; read-only
