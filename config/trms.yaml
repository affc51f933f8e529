# Parameters of the emulated Twin Rotor MIMO System (node trms_node; also read by
# rotor_analysis and rotor_sim). ROS 2 parameter-file layout:
#   ros2 run rotor_plant trms_node --ros-args --params-file config/trms.yaml
# Units are SI (kg, m, s, rad, N m, V). Sources are named per section.
/**:
  ros__parameters:
    # --- node: timing and safety -------------------------------------------------
    mode: realtime            # realtime | lockstep (see docs/contract.md, "Time")
    plant_rate: 1000.0        # integration rate [Hz] (RK4 steps of at most 1/plant_rate)
    sensor_rate: 500.0        # sensor sample rate [Hz] (Ts = 2 ms, as the helicopter paper)
    command_timeout: 0.1      # watchdog: motors off after this long without a valid command [s]
    lockstep_timeout: 1.0     # lock-step: advance anyway after this long without a command [s]
    diagnostics_rate: 2.0     # diagnostics publication rate [Hz]
    seed: 0                   # seed of the sensor-noise generator
    wait_for_controller: false  # real time: start the rig's clock when a controller connects
    await_subscribers: ""     # also wait for these nodes (comma-separated, e.g. /trms/rig_monitor)
    await_clock: ""           # lock-step: also wait for these nodes to subscribe /clock
    stop_after: 0.0           # end the run after this much rig time [s]; 0 = never
    lockstep_acked: false     # lock-step: wait for every reliable reader's acks (0.5x rt)
    realtime_priority: 50     # real time: SCHED_FIFO priority of the process (0 = normal);
                              # warns and runs normally where not permitted (docs/contract.md)

    # --- model: Table 1 of Ekbote et al. ---------------------------------------
    model:
      m_mr: 0.405
      m_m: 0.014
      m_tr: 0.36
      m_t: 0.016
      m_cb: 0.068
      m_b: 0.022
      m_ms: 0.165
      m_ts: 0.095
      m_h: 0.0                # not in Table 1; 0 reproduces the printed A (docs/models.md)
      l_m: 0.246
      l_t: 0.282
      l_b: 0.25
      l_cb: 0.24
      h: 0.06
      r_ms: 0.155
      r_ts: 0.1
      g: 9.81
      J_mr: 0.0002
      J_tr: 0.000026
      k_fv: 0.0000113
      k_fh: 0.00000223
      B_mr: 0.000020972
      B_tr: 0.000011817
      k_tm: 0.00000036457
      k_tr: 0.00000002436
      # Viscous friction. The paper neglects it (and with 0.0 its A is reproduced).
      # No published value was found; 0.01 N m s/rad is an assumption that gives the
      # pitch pendulum mode (1.54 rad/s about hover, inertia ~0.079 kg m^2) a damping
      # ratio of about 0.04, so a released beam swings down and settles within about
      # a minute, as the rig's beam does.
      f_rv: 0.01
      f_rh: 0.01

    # --- DC motors and amplifiers ----------------------------------------------
    # Public TRMS model oelisei/TRMS (after Tastemirov et al. 2017): R = 8 ohm,
    # k_t = k_e = 0.0202, amplifier gains 8.5 (main) and 6.5 (tail), inputs +-2.5 V.
    motor_main:
      resistance: 8.0
      k_t: 0.0202
      k_e: 0.0202
      amplifier_gain: 8.5
      voltage_limit: 2.5
    motor_tail:
      resistance: 8.0
      k_t: 0.0202
      k_e: 0.0202
      amplifier_gain: 6.5
      voltage_limit: 2.5

    # --- mechanical stops (the paper: both angles stay within (-pi/2, pi/2)) ---
    limits:
      pitch_min: -1.5
      pitch_max: 1.5
      yaw_min: -1.5
      yaw_max: 1.5

    # --- sensors ----------------------------------------------------------------
    encoders:
      pitch_counts_per_rev: 4096
      yaw_counts_per_rev: 4096
      zero_at_startup: true   # incremental encoders read zero where the rig was switched on
    tachometers:
      main_gain: 1.0
      tail_gain: 1.0
      noise_std: 0.5          # [rad/s], about 0.25 % of the main rotor's hover speed

    # --- disturbances (flat triplets: start [s], duration [s], torque [N m]) ----
    disturbance:
      # pitch: [2.0, 0.2, 0.05]   # e.g. a 0.05 N m knock on pitch at t = 2 s for 0.2 s
      # yaw: [2.0, 0.2, 0.05]
      cable_stiffness: 0.0    # flat cable on yaw [N m/rad]; 0 = off

    # --- start-up pose ------------------------------------------------------------
    initial:
      at_rest: true           # on gravity's rest pitch, rotors stopped
      pitch: 0.0
      yaw: 0.0
      rotors_at_hover: false

    # --- fault injection (docs/reliability.md): lists of windows of rig time, e.g.
    # faults.encoder_dropout: [9.0, 9.1]; all empty (off) by default. Names:
    # encoder_glitch [start, end, joint, offset], encoder_dropout [start, end],
    # tacho_stuck [start, end], tacho_noise [start, end, std], sensor_delay and
    # command_delay [start, end, delay], command_loss [start, end, probability],
    # motor_gain [start, end, gain 1, gain 2].
