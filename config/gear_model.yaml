# Parameters of the gear_model node (ros__parameters form: --ros-args --params-file config/gear_model.yaml).
# Units in brackets; every parameter is declared with its description and range (ros2 param describe).
gear_model:
  ros__parameters:
    # model to run: a reference model name or a model YAML path
    model: amt_two_speed
    # speed: the measured motor speed drives the model kinematically; torque: the motor torque drives it
    drive_mode: speed
    # the model's drive that the rig's motor feeds
    motor_drive: motor
    # DOF the brake torque acts on (against forward rotation); empty: ignore it
    brake_dof: gear4.theta
    # mesh whose line receives /gear/damping_cmd forces; empty: ignore commands
    damping_mesh: first
    # line index of damping_mesh that receives the commands
    damping_line: 0
    # meshes to publish on /gear/state, separated by spaces; empty: every mesh
    publish_meshes: ''
    # time between published samples [s]
    sample_period: 5.0e-05
    # stream time per block (one MeshStateBlock per mesh) [s]
    block_duration: 0.02
    # RK4 steps per period of the fastest mesh, at least
    steps_per_mesh_period: 64
    # longest RK4 step at any speed (the stiffest support mode sets it) [s]
    max_step: 2.0e-05
    # a damping command for sample k acts from k + this on (>= one block) [s]
    actuation_delay: 0.06
    # a block ending at t uses the newest drive sample stamped <= t - input_delay (> block + transport, so the live run and a replay of its bag agree) [s]
    input_delay: 0.04
    # no drive sample for this long: the input is stale (hold, then ramp down) [s]
    input_timeout: 0.5
    # once stale, ramp the drive (speed or torque) and brake to zero over this time [s]
    safe_ramp: 2.0
    # a DriveState with |motor_speed| above this is rejected [rad/s]
    max_speed: 1600.0
    # a DriveState with |motor_torque| or |brake_torque| above this is rejected [N*m]
    max_torque: 5000.0
    # an error (divergence) keeps the diagnostics at ERROR for this long [s]
    fault_hold: 5.0
