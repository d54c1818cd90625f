# Site tags for a control system written for D-WIS-like rig names, as the Drillbotics virtual
# track's OPC UA server uses (drill-twin opcua --tags config/opcua_drillbotics.yaml). The twin's
# own names and units are SI (the signal table); here each listed variable is browsed under a
# rig tag and served in the rig's units. Not mapped: hookload (the twin models no string weight;
# its W is the weight on bit, W0 the commanded weight).
object: DrillingRig
tags:
  theta_dot: {tag: SurfaceRPM, unit: rpm}
  surface_torque: {tag: SurfaceTorque, unit: kN m}
  omega: {tag: DownholeRPM, unit: rpm}
  T: {tag: DownholeTorque, unit: kN m}
  W: {tag: DownholeWOB, unit: kN}
  W0: {tag: SurfaceWOB, unit: kN}
  v: {tag: ROP, unit: m/h}
  U: {tag: BitPositionFromStart}
  top_drive_speed_setpoint: {tag: SurfaceRPMSetPoint, unit: rpm}
  W0_setpoint: {tag: WOBSetPoint, unit: kN}
  motor_torque_command: {tag: TopDriveTorqueCommand, unit: kN m}
