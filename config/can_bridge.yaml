# Parameters of the can_bridge node (ros__parameters form: --ros-args --params-file config/can_bridge.yaml).
# Units in brackets; every parameter is declared with its description and range (ros2 param describe).
# docs/can.md: the DBC, the pty set-up, the rejection causes.
can_bridge:
  ros__parameters:
    # python-can interface: slcan (serial port or pty), virtual (in-process), socketcan (a rig PC's CAN card) (one of: slcan, virtual, socketcan)
    interface: slcan
    # bus channel: the slcan serial port / pty path, the virtual channel name, or the socketcan interface (can0); '' = the rig simulator's default pty, /tmp/gear_dynamics_rig_<ROS_DOMAIN_ID>.pty
    channel: ''
    # CAN bit rate (slcan sets it on the adapter; socketcan takes the interface's) [bit/s]
    bitrate: 500000
    # slcan serial reading: buffered (all waiting bytes per call, gear_dynamics.io.slcan) or python-can (its stock one byte per call) (one of: buffered, python-can)
    slcan_reader: buffered
    # wait after opening the slcan serial port before the first command (python-can's default 2 s suits slow USB adapters; a pty needs none) [s]
    slcan_sleep_after_open: 0.05
    # DBC file of the rig ('' = the package's config/rig.dbc)
    dbc_path: ''
    # header.frame_id of /rig/drive: the drive line's name
    frame_id: rig
    # the drive is stale when its heartbeat or its status frames are older than this; status frames then are rejected (stale_heartbeat) and /rig/drive stops [s]
    heartbeat_timeout: 0.5
    # publish /rig/drive only while a fresh brake status is known (false: brake_torque NaN meanwhile, which gear_model refuses)
    require_brake: true
    # largest accepted rolling-counter step (frames lost in between + 1)
    max_counter_step: 3
    # no /gear/damping_cmd block for this long: one disabled command frame is sent so the actuator lets go [s]
    command_timeout: 0.5
    # send the suite heartbeat at the DBC's rate
    send_heartbeat: true
    # publish every raw frame on /rig/can/rx and /rig/can/tx
    publish_raw: true
    # first wait before reopening a lost bus [s]
    reopen_initial_s: 0.1
    # longest wait between reopen attempts (the wait doubles up to it) [s]
    reopen_max_s: 5.0
    # bus read timeout (how often the reader thread checks for shutdown) [s]
    recv_timeout: 0.05
