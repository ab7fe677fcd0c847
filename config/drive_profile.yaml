# Parameters of the drive_profile node (ros__parameters form: --ros-args --params-file config/drive_profile.yaml).
# Units in brackets; every parameter is declared with its description and range (ros2 param describe).
drive_profile:
  ros__parameters:
    # kind of profile
    profile: run_up
    # constant speed, or the run-up's start speed [rpm]
    speed_rpm: 0.0
    # run-up end speed [rpm]
    end_rpm: 3000.0
    # run-up: time at speed_rpm before the ramp [s]
    start_hold_s: 0.0
    # run-up: ramp time [s]
    ramp_s: 10.0
    # run-up: time at end_rpm after the ramp [s]
    hold_s: 5.0
    # steps: times from which each speed holds (first 0) [s]
    step_times_s: [0.0]
    # steps: speed held from each time [rpm]
    step_speeds_rpm: [0.0]
    # motor torque setpoint (torque-driven models) [N*m]
    motor_torque: 0.0
    # brake torque setpoint (resists forward rotation) [N*m]
    brake_torque: 0.0
    # csv: file with columns time_s, speed_rpm[, motor_torque_Nm, brake_torque_Nm]
    csv_path: ''
    # publishing rate [Hz]
    rate: 100.0
    # stop publishing after this time; 0: never [s]
    duration: 0.0
