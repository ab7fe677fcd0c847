# The main job (bash tools/main.sh): the rig simulator drives the whole suite over CAN.
#   rig_simulator --slcan over a pty--> can_bridge --/rig/drive--> gear_model --/gear/state-->
#   mesh_analyzer (/gear/analysis) + delay_controller (/gear/damping_cmd --> gear_model and
#   can_bridge --> command frames --> rig_simulator); the rig simulator's "measured" DTE on
#   /rig/measured; every topic recorded to {run_dir}/bag.
# Run-up 0 -> 4366 rpm in 8 s against a 100 N m brake, then a hold (the operating point where docs/control.md measured the
# controller setting of config/delay_controller.yaml); the controller is enabled from 12 s to 16 s of the
# run (times count from the moment every node is up).
description: rig simulator -> CAN -> can_bridge -> gear_model -> mesh_analyzer + delay_controller -> CAN, recorded
duration: 20.0
nodes:
  - executable: recorder
    params: {output: "{run_dir}/bag"}
  - executable: mesh_analyzer
    params_file: mesh_analyzer.yaml
  - executable: delay_controller
    params_file: delay_controller.yaml
  - executable: live_view
    params_file: live_view.yaml
    params: {port: 8765}
    wait: "log:serving on ws://"
    enabled: false              # the operator's Foxglove view (docs/live_view.md): set true to watch
  - executable: gear_model
    params_file: gear_model.yaml
    barrier: true               # every consumer is up before the rig starts its profile
  - executable: rig_simulator
    params_file: rig_simulator.yaml
    params: {pty_link: "{run_dir}/rig.pty", profile: run_up, speed_rpm: 0.0, end_rpm: 4366.0, ramp_s: 8.0,
             brake_torque: 100.0,
             hold_s: 600.0}
    wait: "log:pty ready"
    barrier: true               # the bridge opens the pty the simulator creates
  - executable: can_bridge
    params_file: can_bridge.yaml
    params: {channel: "{run_dir}/rig.pty"}
actions:
  - {at: 12.0, service: /delay_controller/enable, type: std_srvs/srv/SetBool, request: {data: true}}
  - {at: 16.0, service: /delay_controller/enable, type: std_srvs/srv/SetBool, request: {data: false}}
