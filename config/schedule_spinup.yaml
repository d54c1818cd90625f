# Controller schedule: spin the top drive up from rest over 10 s to 120 rpm, hold until t = 60 s,
# step to 80 rpm, and lower the weight on bit from 172 kN to 150 kN over 5 s from t = 90 s.
# The simulator's start state ('paper' or 'nominal') already turns at Omega0: the first command
# (0 rpm) brakes the top drive at t = 0. Times are simulated seconds from the start (or reset).
description: spin-up over 10 s to 120 rpm, step to 80 rpm at t = 60 s, W0 ramp at t = 90 s
top_drive_speed:          # [rad/s]; keys ending in _rpm are in rpm
  initial_rpm: 0.0
  segments:
    - ramp: {to_rpm: 120.0, duration: 10.0}
    - hold: {duration: 50.0}
    - step: {to_rpm: 80.0}
W0:                       # [N]
  initial: 172.0e+3
  segments:
    - ramp: {at: 90.0, to: 150.0e+3, duration: 5.0}
