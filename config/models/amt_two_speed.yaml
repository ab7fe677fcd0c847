# Two-speed AMT helical gear system, 11 DOF bending-torsion-axial (the AMT paper,
# docs/references.md, parameter table "as published").
#   q = {x1, y1, x2, y2, theta_m, x3, y3, theta3, x4, y4, theta4}
#     = {gear1.x, gear1.y, gear2.x, gear2.y, input.theta, gear3.x, gear3.y, gear3.theta,
#        gear4.x, gear4.y, gear4.theta}     (x axial, y transverse along the line of action)
# First gear engaged: pair 1-4 carries the load, pair 2-3 idles (gear 3 on a needle bearing).
# Motor torque on theta_m (drive "motor") against the paper's road load T_f(w) on the output
# shaft. Every chosen number (shafts, vehicle, split of the shaft mass, idler drag, support
# damping) and its derivation: docs/models/amt_two_speed.md. A prescribed-speed variant:
# amt_two_speed_kinematic.yaml (identical except the drive).
model:
  name: amt_two_speed
  units: SI
  description: two-speed AMT, first gear, helical pairs 1-4 (loaded) and 2-3 (idling), 11 DOF
  runaway_limit: 1.0e+6          # |velocity| (rad/s, m/s) or |translation| (m) beyond this = diverged
bodies:
  # gears 1 and 2 are cut on the input shaft (table: mass "-"): each station carries half the
  # input-shaft mass (0.84 kg); their common spin theta_m is the input body's
  - {name: gear1, dofs: [x, y], mass: 0.42, base_radius: 20.89e-3}
  - {name: gear2, dofs: [x, y], mass: 0.42, base_radius: 28.26e-3}
  - {name: input, dofs: [theta], inertia: 0.0482}          # motor-input shaft assembly
  - {name: gear3, dofs: [x, y, theta], mass: 1.49, inertia: 25.41e-4, base_radius: 51.53e-3}
  # gear 4 is fixed to the output shaft: mass 1.98 + 2.79 kg, inertia 55.67e-4 + 2e-3 kg m^2
  - {name: gear4, dofs: [x, y, theta], mass: 4.77, inertia: 7.567e-3, base_radius: 58.98e-3}
meshes:
  - name: first                 # gears 1 (17 T) - 4 (48 T), loaded
    type: helical
    coupling: bending_torsion_axial
    pinion: gear1
    pinion_rotation: input.theta
    gear: gear4
    teeth_pinion: 17
    teeth_gear: 48
    helix_angle_deg: 16.10491905    # base helix: atan(tan 17.08 deg x cos 20 deg), see the doc
    axial_error: as_printed         # the paper's "- e sin(b_b)" in d_x; "consistent": + e sin(b_b) (see the doc)
    stiffness: {mean: 2.229e+8, harmonics: [{order: 1, amplitude: 0.82e+8}]}
    transmission_error: {harmonics: [{order: 1, amplitude: 5.0e-6, phase_rad: -1.5707963267948966}]}  # e sin(Phi)
    backlash_half: 1.0e-5
    damping: {coefficient: 3488.97}   # 2 xi sqrt(k0 I_m I_4 / (r1^2 I_4 + r4^2 I_m)), xi = 0.08
  - name: second                # gears 2 (23 T) - 3 (42 T), unloaded (idling)
    type: helical
    coupling: bending_torsion_axial
    pinion: gear2
    pinion_rotation: input.theta
    gear: gear3
    teeth_pinion: 23
    teeth_gear: 42
    helix_angle_deg: 16.10491905
    axial_error: as_printed
    stiffness: {mean: 2.246e+8, harmonics: [{order: 1, amplitude: 0.80e+8}]}
    transmission_error: {harmonics: [{order: 1, amplitude: 5.0e-6, phase_rad: -1.5707963267948966}]}
    backlash_half: 1.0e-5
    damping: {coefficient: 2327.29}   # 2 xi sqrt(k0 I_m I_3 / (r2^2 I_3 + r3^2 I_m)), xi = 0.08
couplings:
  # Shaft + support stiffness matrices K = F^-1, F = Euler-Bernoulli influence coefficients of a
  # simply supported shaft (span 150 mm, stations at 45 / 105 mm, E = 206 GPa; input d = 30 mm,
  # output d = 35 mm) plus the bearings' compliance (radial 4.884e+8, axial 6.708e+8 N/m at the
  # locating bearing), the needle bearing (3.207e+9) and axial contact (2.06e+8) in series with
  # the idler gear 3. Damping: stiffness-proportional, 2 % at each matrix's lowest mode.
  - name: input_shaft_radial
    dofs: [gear1.y, gear2.y]
    stiffness_matrix: [[4.177446e+8, -3.418312e+8], [-3.418312e+8, 4.177446e+8]]
    damping_matrix: [[1.242900e+3, -1.017037e+3], [-1.017037e+3, 1.242900e+3]]
  - name: input_shaft_axial
    dofs: [gear1.x, gear2.x]
    stiffness_matrix: [[2.982499e+9, -2.426880e+9], [-2.426880e+9, 2.426880e+9]]
    damping_matrix: [[4.776911e+3, -3.887006e+3], [-3.887006e+3, 3.887006e+3]]
  - name: output_shaft_radial
    dofs: [gear3.y, gear4.y]
    stiffness_matrix: [[5.352938e+8, -4.318398e+8], [-4.318398e+8, 5.727433e+8]]
    damping_matrix: [[3.459059e+3, -2.790541e+3], [-2.790541e+3, 3.701057e+3]]
  - name: output_shaft_axial
    dofs: [gear3.x, gear4.x]
    stiffness_matrix: [[1.939074e+8, -1.939074e+8], [-1.939074e+8, 7.760453e+8]]
    damping_matrix: [[9.148364e+2, -9.148364e+2], [-9.148364e+2, 3.661307e+3]]
loads:
  # T_f = (m g f + C_D A v^2 / 21.15) r_w / (eta_t i_0) on the output shaft, v = w_out r_w / i_0
  # (compact EV, chosen; the paper gives the law, not the vehicle)
  - name: road_load
    dof: gear4.theta
    type: road_load
    vehicle: {mass_kg: 1500.0, rolling_resistance: 0.012, drag_coefficient: 0.29, frontal_area_m2: 2.2,
              tyre_radius_m: 0.30, air_density_kg_m3: 1.2255319, efficiency: 0.95, ratio: 3.6}
  # spin loss of the idler on its needle bearing (chosen, 0.1 N m; not in the paper, whose model
  # has none: `reproduce amt-two-speed` sets it to 0 and shows 0.1 as a variant): gives it a flank to rest on
  - {name: idler_drag, dof: gear3.theta, type: road_load, C0: 0.1, C1: 0.0}
drives:
  # motor torque (N m); default: the steady torque at 6000 rpm, T_f(222.54 rad/s) r1/r4 + 0.1 r2/r3
  - {name: motor, dof: input.theta, mode: torque, value: 9.71845}
initial_conditions:             # 6000 rpm, rigid rolling on the base radii (r1/r4, r2/r3)
  input.theta: {position: 0.0, velocity: 628.3185307179586}
  gear4.theta: {position: 0.0, velocity: 222.542795976571}
  gear3.theta: {position: 0.0, velocity: 344.5814414533187}
solver: {method: rk4, steps_per_mesh_period: 64}
