# A tooth fault caught live (docs/condition.md): the rig simulator's "real" gearbox gets a stiffness
# loss on tooth 5 of the loaded pinion (mesh first, gear1, 17 teeth) at 14 s of its profile, growing
# to 10 % within 2 s; condition_monitor compares /rig/measured with the healthy live model on
# /gear/state and raises /diagnostics to ERROR with the suspected tooth. 1000 rpm against a 100 N m
# brake (a speed the baseline learns in 3 s: 10 windows of 5 revolutions); every topic recorded, so
#   gear-dynamics condition {run_dir}/bag
# computes the same offline.
description: rig simulator with a growing tooth fault -> CAN -> gear_model -> condition_monitor, recorded
duration: 25.0
nodes:
  - executable: recorder
    params: {output: "{run_dir}/bag"}
  - executable: condition_monitor
    params_file: condition_monitor.yaml
  - executable: mesh_analyzer
    params_file: mesh_analyzer.yaml
  - executable: gear_model
    params_file: gear_model.yaml
    barrier: true               # every consumer is up before the rig starts its profile
  - executable: rig_simulator
    params_file: rig_simulator.yaml
    params: {pty_link: "{run_dir}/rig.pty", profile: constant, speed_rpm: 1000.0, brake_torque: 100.0,
             fault_mesh: first, fault_gear: pinion, fault_tooth: 5, fault_loss: 0.1, fault_start_s: 14.0,
             fault_growth_per_s: 0.05}
    wait: "log:pty ready"
    barrier: true               # the bridge opens the pty the simulator creates
  - executable: can_bridge
    params_file: can_bridge.yaml
    params: {channel: "{run_dir}/rig.pty"}
