# The suite with no rig: drive_profile publishes /rig/drive (a run-up and a hold), the model,
# the analyzer and the controller run on it, everything is recorded to {run_dir}/bag.
description: drive_profile (run-up 0 -> 6000 rpm, hold) -> gear_model -> mesh_analyzer + delay_controller, recorded
duration: 20.0
nodes:
  - executable: recorder
    params: {output: "{run_dir}/bag"}
  - executable: gear_model
    params_file: gear_model.yaml
  - executable: mesh_analyzer
    params_file: mesh_analyzer.yaml
  - executable: delay_controller
    params_file: delay_controller.yaml
  - executable: drive_profile
    params_file: drive_profile.yaml
    params: {profile: run_up, speed_rpm: 0.0, end_rpm: 6000.0, ramp_s: 8.0, hold_s: 60.0}
actions:
  - {at: 12.0, service: /delay_controller/enable, type: std_srvs/srv/SetBool, request: {data: true}}
  - {at: 16.0, service: /delay_controller/enable, type: std_srvs/srv/SetBool, request: {data: false}}
