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
recovery:
  description: >-
    The motors held off twice (docs/reliability.md): the link loses every command
    for 0.5 s at 10 s while the samples flow (the plant's watchdog turns the motors
    off, the arm falls; only the plant knows), then the encoders drop out for 0.7 s
    at 16 s (a stall: the controller hears nothing). The true plant is the nominal
    model; the controller should be back on its path within 5 s of each. 24 s.
  duration: 24.0
  event_time: 0.0
  plant:
    faults.command_loss: [10.0, 10.5, 1.0]
    faults.encoder_dropout: [16.0, 16.7]
identification:
  description: >-
    Identification experiment (docs/calibration.md, rotor_calibrate heli3dof): from rest
    on the elevation stop the controller follows the square-wave references (23); from
    5 s to 88 s a random binary signal of +-0.4 V on each motor, held 0.2 s per sign, is
    added to its voltages, so the arm moves off the references' steady states. The true
    plant is the one in the parameter file. 90 s.
  duration: 90.0
  event_time: 0.0
  plant: {}
  controller:
    excitation.kind: prbs
    excitation.amplitude: [0.4, 0.4]
    excitation.start: 5.0
    excitation.end: 88.0
    excitation.ramp: 1.0
    excitation.bit_time: 0.2
    excitation.seed: 2
