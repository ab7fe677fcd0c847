# Parameters of the delay_controller node (ros__parameters form: --ros-args --params-file config/delay_controller.yaml).
# Units in brackets; every parameter is declared with its description and range (ros2 param describe).
# The gains and delays are the demo setting for amt_two_speed mesh first (docs/control.md):
# predicted stable for every delay at gear_model's actuation_delay 0.06 s.
delay_controller:
  ros__parameters:
    # model of the stability prediction: a reference model name or a model YAML path
    model: amt_two_speed
    # mesh whose DTE is fed back and whose line is actuated (MeshStateBlock.mesh_name)
    mesh: first
    # line index of the mesh (0: transverse / line of action, the DTE of /gear/state)
    line: 0
    # how gear_model drives the model (speed: the motor DOF is prescribed and leaves the linear model; torque: it stays) (one of: speed, torque)
    drive_mode: speed
    # the model's drive the rig's motor feeds (speed mode)
    motor_drive: motor
    # g_d: command per metre of delayed DTE [N/m (unit force) or N*m/m (torque)]
    displacement_gain: 0.0
    # g_v: command per m/s of delayed DTE rate (damping: < 0 at short delays) [N*s/m (unit force) or N*m*s/m (torque)]
    velocity_gain: -5000.0
    # tau_d of the law (rounded to whole samples of the stream) [s]
    displacement_delay: 0.0
    # tau_v of the law (rounded to whole samples of the stream) [s]
    velocity_delay: 0.00065
    # transport: gear_model applies command k from t_k + this on (its parameter of the same name); added to the law's delays in the stability prediction [s]
    actuation_delay: 0.06
    # the state stream's sample period assumed for the prediction at start (gear_model's); a stream with another one is predicted again [s]
    sample_period: 5.0e-05
    # corner of the first-order high-pass on the DTE before the law (0: off) [Hz]
    washout_hz: 2.0
    # saturation |command| <= this [N (unit force) or N*m (torque)]
    command_limit: 500.0
    # slew-rate limit |d command / dt| <= this [N/s (unit force) or N*m/s (torque)]
    rate_limit: 10000000.0
    # no state block for this long: stale input, commands zeroed [s]
    input_timeout: 0.5
    # allow enabling a setting predicted unstable (diagnostics WARN)
    allow_unstable: false
    # command unit: force along the mesh line (N) or torque on the pinion shaft (N*m, the force times the line's pinion-spin coefficient) (one of: force, torque)
    unit: force
    # model run before linearising (which lines are in contact, bearing loads); 0: every line in contact [s]
    operating_point_settle: 0.3
    # a non-finite input keeps diagnostics at ERROR for this long [s]
    fault_hold: 2.0
