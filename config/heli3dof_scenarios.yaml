# Scenarios of the helicopter closed loop, used by `rig heli3dof --scenario NAME` and
# `rotor_sim heli3dof --scenario NAME`. Overrides are heli3dof_node parameters
# (dotted names, as in config/heli3dof.yaml). The reference inputs (23) are the
# controller's (config/mfc.yaml).
nominal:
  description: >-
    The true plant is the nominal model; start at rest on the elevation stop and
    follow the square-wave references (23) for 90 s (Section 4.2).
  duration: 90.0
  event_time: 0.0
  plant: {}
paper_comparison:
  description: >-
    The identification study of Sections 4-5: the true plant is off the nominal
    one (p1 15 % larger in magnitude, thrust gain p4 15 % smaller), a constant
    torque of -0.1 N m pulls the elevation down and one of 0.03 N m turns the
    travel (say, the cable); quantised encoders; 90 s.
  duration: 90.0
  event_time: 0.0
  plant:
    true_plant.p_scale: [1.15, 1.0, 1.0, 0.85, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    true_plant.torque_elevation: -0.1
    true_plant.torque_travel: 0.03
