# mesh_analyzer parameters (ros__parameters form: --ros-args --params-file config/mesh_analyzer.yaml).
# Every parameter with its default; descriptions and ranges: gear_dynamics/nodes/mesh_analyzer.py (PARAMS).
mesh_analyzer:
  ros__parameters:
    window: 0.5              # s, analysed window per mesh
    hop: 0.2                 # s of samples between analyses: 5 analyses per second per mesh
    mesh: ''                 # '' = every mesh on /gear/state
    poincare_phase: 0.0      # rad, mesh phase of the Poincare section
    pinion_teeth: 0          # 0 = inferred from mesh phase / pinion angle
    chaos_indicators_always: false   # false: 0-1 test and Lyapunov only when the section does not repeat
    stability_map: amt_two_speed     # config/stability_maps/amt_two_speed.yaml (applies to model amt_two_speed, mesh first)
    lookahead: 5.0           # s, speed trend extrapolated this far for the unstable-band check
    stale_after: 2.0         # s without /gear/state -> WARN
