# EV paper (docs/references.md): two-stage helical EV
# transmission, 30 DOF, dimensionless, table 1. Every number and choice: docs/models/ev_two_stage.md.
# The numbers are an SI design (test/test_model_ev.py: SI_DESIGN) mapped by
# gear_dynamics/model/dimensionless.py; test_yaml_matches_si_design checks each of them.
#   lengths / b_c (half backlash, 70 um), time x w_n (w_n = sqrt(K_p/m_e) = 5000 rad/s),
#   angles in rad, masses / m_e (1 kg), inertias / (m_e b_c^2), forces / (K_p b_c) = / 1750 N,
#   torques / (K_p b_c^2) = / 0.1225 N m. Stage-1 mesh frequency ratio w = 20 x pinion1 speed.
# Frame (all bodies): x axial, y parallel to both lines of action (positive the way the
# stage-1 contact moves), z normal to them (gravity along -z). theta: spin, positive in the
# driven direction (input shaft and output gear about -x, intermediate shaft about +x).
model:
  name: ev_two_stage
  units: dimensionless
  description: EV two-stage helical transmission, 30 DOF (EV paper, table 1), dimensionless
  scales: {length_m: 7.0e-05, mass_kg: 1, stiffness_N_per_m: 25000000}
# 5 bodies x 6 DOF = 30: motor rotor and input pinion (input shaft), stage-1 gear and
# stage-2 pinion (intermediate shaft), output gear. Spin inertias make the stage-1 equivalent
# mass 1 (m_e) and the stage-2 one equal to its mean stiffness (same w_n).
bodies:
  - name: rotor
    dofs: [x, y, z, theta, rot_y, rot_z]
    mass: 2
    inertia: 1020408.163
    tilt_inertia: 510204.0816
  - name: pinion1
    dofs: [x, y, z, theta, rot_y, rot_z]
    mass: 0.4
    inertia: 28833.37866
    tilt_inertia: 20408.16327
  - name: gear1
    dofs: [x, y, z, theta, rot_y, rot_z]
    mass: 1.2
    inertia: 390331.8637
    tilt_inertia: 204081.6327
  - name: pinion2
    dofs: [x, y, z, theta, rot_y, rot_z]
    mass: 0.4
    inertia: 90620.13816
    tilt_inertia: 30612.2449
  - name: gear2
    dofs: [x, y, z, theta, rot_y, rot_z]
    mass: 1.5
    inertia: 1359302.072
    tilt_inertia: 714285.7143
# Shafts: 12x12 Euler-Bernoulli beam elements (steel, d 20 mm; input 100 mm, intermediate
# 50 mm), DOF order x, y, z, theta, rot_y, rot_z per body; damping = 1e-6 s x stiffness.
# housing_*: linearised axial locating bearings and the output shaft's tilt stiffness.
couplings:
  - name: input_shaft
    dofs: [rotor.x, rotor.y, rotor.z, rotor.theta, rotor.rot_y, rotor.rot_z,
           pinion1.x, pinion1.y, pinion1.z, pinion1.theta, pinion1.rot_y, pinion1.rot_z]
    stiffness_matrix:
      - [25.98725443, 0, 0, 0, 0, 0, -25.98725443, 0, 0, 0, 0, 0]
      - [0, 0.7796176329, 0, 0, 0, 556.8697378, 0, -0.7796176329, 0, 0, 0, 556.8697378]
      - [0, 0, 0.7796176329, 0, -556.8697378, 0, 0, 0, -0.7796176329, 0, -556.8697378, 0]
      - [0, 0, 0, 101990.7945, 0, 0, 0, 0, 0, -101990.7945, 0, 0]
      - [0, 0, -556.8697378, 0, 530352.1312, 0, 0, 0, 556.8697378, 0, 265176.0656, 0]
      - [0, 556.8697378, 0, 0, 0, 530352.1312, 0, -556.8697378, 0, 0, 0, 265176.0656]
      - [-25.98725443, 0, 0, 0, 0, 0, 25.98725443, 0, 0, 0, 0, 0]
      - [0, -0.7796176329, 0, 0, 0, -556.8697378, 0, 0.7796176329, 0, 0, 0, -556.8697378]
      - [0, 0, -0.7796176329, 0, 556.8697378, 0, 0, 0, 0.7796176329, 0, 556.8697378, 0]
      - [0, 0, 0, -101990.7945, 0, 0, 0, 0, 0, 101990.7945, 0, 0]
      - [0, 0, -556.8697378, 0, 265176.0656, 0, 0, 0, 556.8697378, 0, 530352.1312, 0]
      - [0, 556.8697378, 0, 0, 0, 265176.0656, 0, -556.8697378, 0, 0, 0, 530352.1312]
    damping_matrix:
      - [0.1299362722, 0, 0, 0, 0, 0, -0.1299362722, 0, 0, 0, 0, 0]
      - [0, 0.003898088165, 0, 0, 0, 2.784348689, 0, -0.003898088165, 0, 0, 0, 2.784348689]
      - [0, 0, 0.003898088165, 0, -2.784348689, 0, 0, 0, -0.003898088165, 0, -2.784348689, 0]
      - [0, 0, 0, 509.9539723, 0, 0, 0, 0, 0, -509.9539723, 0, 0]
      - [0, 0, -2.784348689, 0, 2651.760656, 0, 0, 0, 2.784348689, 0, 1325.880328, 0]
      - [0, 2.784348689, 0, 0, 0, 2651.760656, 0, -2.784348689, 0, 0, 0, 1325.880328]
      - [-0.1299362722, 0, 0, 0, 0, 0, 0.1299362722, 0, 0, 0, 0, 0]
      - [0, -0.003898088165, 0, 0, 0, -2.784348689, 0, 0.003898088165, 0, 0, 0, -2.784348689]
      - [0, 0, -0.003898088165, 0, 2.784348689, 0, 0, 0, 0.003898088165, 0, 2.784348689, 0]
      - [0, 0, 0, -509.9539723, 0, 0, 0, 0, 0, 509.9539723, 0, 0]
      - [0, 0, -2.784348689, 0, 1325.880328, 0, 0, 0, 2.784348689, 0, 2651.760656, 0]
      - [0, 2.784348689, 0, 0, 0, 1325.880328, 0, -2.784348689, 0, 0, 0, 2651.760656]
  - name: intermediate_shaft
    dofs: [gear1.x, gear1.y, gear1.z, gear1.theta, gear1.rot_y, gear1.rot_z,
           pinion2.x, pinion2.y, pinion2.z, pinion2.theta, pinion2.rot_y, pinion2.rot_z]
    stiffness_matrix:
      - [51.97450886, 0, 0, 0, 0, 0, -51.97450886, 0, 0, 0, 0, 0]
      - [0, 6.236941063, 0, 0, 0, 2227.478951, 0, -6.236941063, 0, 0, 0, 2227.478951]
      - [0, 0, 6.236941063, 0, -2227.478951, 0, 0, 0, -6.236941063, 0, -2227.478951, 0]
      - [0, 0, 0, 203981.5889, 0, 0, 0, 0, 0, -203981.5889, 0, 0]
      - [0, 0, -2227.478951, 0, 1060704.262, 0, 0, 0, 2227.478951, 0, 530352.1312, 0]
      - [0, 2227.478951, 0, 0, 0, 1060704.262, 0, -2227.478951, 0, 0, 0, 530352.1312]
      - [-51.97450886, 0, 0, 0, 0, 0, 51.97450886, 0, 0, 0, 0, 0]
      - [0, -6.236941063, 0, 0, 0, -2227.478951, 0, 6.236941063, 0, 0, 0, -2227.478951]
      - [0, 0, -6.236941063, 0, 2227.478951, 0, 0, 0, 6.236941063, 0, 2227.478951, 0]
      - [0, 0, 0, -203981.5889, 0, 0, 0, 0, 0, 203981.5889, 0, 0]
      - [0, 0, -2227.478951, 0, 530352.1312, 0, 0, 0, 2227.478951, 0, 1060704.262, 0]
      - [0, 2227.478951, 0, 0, 0, 530352.1312, 0, -2227.478951, 0, 0, 0, 1060704.262]
    damping_matrix:
      - [0.2598725443, 0, 0, 0, 0, 0, -0.2598725443, 0, 0, 0, 0, 0]
      - [0, 0.03118470532, 0, 0, 0, 11.13739476, 0, -0.03118470532, 0, 0, 0, 11.13739476]
      - [0, 0, 0.03118470532, 0, -11.13739476, 0, 0, 0, -0.03118470532, 0, -11.13739476, 0]
      - [0, 0, 0, 1019.907945, 0, 0, 0, 0, 0, -1019.907945, 0, 0]
      - [0, 0, -11.13739476, 0, 5303.521312, 0, 0, 0, 11.13739476, 0, 2651.760656, 0]
      - [0, 11.13739476, 0, 0, 0, 5303.521312, 0, -11.13739476, 0, 0, 0, 2651.760656]
      - [-0.2598725443, 0, 0, 0, 0, 0, 0.2598725443, 0, 0, 0, 0, 0]
      - [0, -0.03118470532, 0, 0, 0, -11.13739476, 0, 0.03118470532, 0, 0, 0, -11.13739476]
      - [0, 0, -0.03118470532, 0, 11.13739476, 0, 0, 0, 0.03118470532, 0, 11.13739476, 0]
      - [0, 0, 0, -1019.907945, 0, 0, 0, 0, 0, 1019.907945, 0, 0]
      - [0, 0, -11.13739476, 0, 2651.760656, 0, 0, 0, 11.13739476, 0, 5303.521312, 0]
      - [0, 11.13739476, 0, 0, 0, 2651.760656, 0, -11.13739476, 0, 0, 0, 5303.521312]
  - {name: housing_rotor_x, dof: rotor.x, stiffness: 4, damping: 0.04}
  - {name: housing_gear1_x, dof: gear1.x, stiffness: 4, damping: 0.04}
  - {name: housing_gear2_x, dof: gear2.x, stiffness: 4, damping: 0.04}
  - {name: housing_gear2_rot_y, dof: gear2.rot_y, stiffness: 1020408.163, damping: 2040.816327}
  - {name: housing_gear2_rot_z, dof: gear2.rot_z, stiffness: 1020408.163, damping: 2040.816327}
# Deep-groove ball bearings (6205 input, 6206 intermediate, 6208 output): Hertz n = 3/2
# (the paper prints 2/3: a misprint), 7 um radial clearance, elements carried by the cage
# at (1 - D/d_m)/2 of the shaft speed -> time-varying support stiffness.
bearings:
  - name: rotor_bearing
    y: rotor.y
    z: rotor.z
    elements: 9
    contact_stiffness: 2.342648074
    exponent: 1.5
    radial_clearance: 0.1
    contact_angle_deg: 0.0
    cage: {dof: rotor.theta, ratio: -0.3969090909}
    damping: 0.1
  - name: pinion1_bearing
    y: pinion1.y
    z: pinion1.z
    elements: 9
    contact_stiffness: 2.342648074
    exponent: 1.5
    radial_clearance: 0.1
    contact_angle_deg: 0.0
    cage: {dof: pinion1.theta, ratio: -0.3969090909}
    damping: 0.1
  - name: gear1_bearing
    y: gear1.y
    z: gear1.z
    elements: 9
    contact_stiffness: 2.576912882
    exponent: 1.5
    radial_clearance: 0.1
    contact_angle_deg: 0.0
    cage: {dof: gear1.theta, ratio: 0.3964673913}
    damping: 0.1
  - name: pinion2_bearing
    y: pinion2.y
    z: pinion2.z
    elements: 9
    contact_stiffness: 2.576912882
    exponent: 1.5
    radial_clearance: 0.1
    contact_angle_deg: 0.0
    cage: {dof: pinion2.theta, ratio: 0.3964673913}
    damping: 0.1
  - name: gear2_bearing
    y: gear2.y
    z: gear2.z
    elements: 9
    contact_stiffness: 2.945043293
    exponent: 1.5
    radial_clearance: 0.1
    contact_angle_deg: 0.0
    cage: {dof: gear2.theta, ratio: -0.3941666667}
    damping: 0.1
# Meshes: one normal line of action each, DTE = n.(u_pinion - u_gear) at the pitch point
# (spin, transverse, axial and tilt terms; derivation in the doc). stiffness_factor = cos(a_n)
# and the damping coefficient 2 zeta m_eq (also x cos(a_n)) give the paper's stage equation
#   x'' + 2 zeta cos(a_n) x' + kappa(Phi) cos(a_n) f_b(x) = f0 + f cos(Phi).
# stage1: table 1 (kappa = 0.0437, zeta 0.05). stage2: stiffness FROM GEOMETRY (m_n 0.773 mm,
# 19/57 teeth, b 6.58 mm, helix 12.5 deg, steel), 6 harmonics of k(Phi)/K_p, computed when the
# model loads; it gives
# kappa = 0.1619 (table 0.1623) and f0 = 0.0400 (table 0.04); zeta 0.03.
meshes:
  - name: stage1
    type: generic
    teeth_pinion: 20
    phase: {dof: pinion1.theta}
    stiffness:
      mean: 1
      harmonics:
        - {order: 1, cos: 0.0437, sin: 0}
    backlash_half: 1.0
    damping: {coefficient: 0.1}
    lines:
      - name: line_of_action
        stiffness_factor: 0.9396926208
        terms:
          pinion1.theta: 134.241803
          gear1.theta: -382.5891385
          pinion1.y: 0.9359943395
          gear1.y: -0.9359943395
          pinion1.x: 0.3520150515
          gear1.x: -0.3520150515
          pinion1.rot_y: 50.48656087
          gear1.rot_y: 143.8866985
          pinion1.rot_z: -19.81872883
          gear1.rot_z: -56.48337716
  - name: stage2
    type: generic
    teeth_pinion: 19
    phase: {dof: pinion2.theta}
    stiffness:                # from geometry (N/m), divided by model.scales.stiffness_N_per_m = K_p
      geometry: {module_m: 0.773e-3, teeth_pinion: 19, teeth_gear: 57, face_width_m: 6.58e-3,
                 helix_angle_deg: 12.5}
      harmonics: 6
    backlash_half: 1.0
    damping: {coefficient: 0.3496827722}
    lines:
      - name: line_of_action
        stiffness_factor: 0.9396926208
        terms:
          pinion2.theta: 98.58046801
          gear2.theta: -295.741404
          pinion2.y: -0.9790984869
          gear2.y: 0.9790984869
          pinion2.x: 0.2033867081
          gear2.x: -0.2033867081
          pinion2.rot_y: 20.47797759
          gear2.rot_y: 61.43393276
          pinion2.rot_z: 7.634338607
          gear2.rot_z: 22.90301582
# f0: the motor torque (drive) is f0_1 x a_1, the output load balances it, so the mean
# stage-1 mesh force is f0_1 = 0.06 and the stage-2 one f0_2 x kappa2_mean. f cos(Phi): a torque
# pair on the stage-1 pinion/gear (f a_1, -f a_2), i.e. a force f cos(Phi) along the stage-1
# line with no rigid-body component; f = 0.05 (table 4 range 0-0.1, chosen).
loads:
  - {name: dynamic_load_pinion1, dof: pinion1.theta, type: harmonic, mesh: stage1, order: 1, amplitude: 6.712090148}
  - {name: dynamic_load_gear1, dof: gear1.theta, type: harmonic, mesh: stage1, order: 1, amplitude: -19.12945692}
  - {name: output_load, dof: gear2.theta, type: constant, value: -68.86604492}
  - {name: gravity_rotor, dof: rotor.z, type: constant, value: -0.01121142857}
  - {name: gravity_pinion1, dof: pinion1.z, type: constant, value: -0.002242285714}
  - {name: gravity_gear1, dof: gear1.z, type: constant, value: -0.006726857143}
  - {name: gravity_pinion2, dof: pinion2.z, type: constant, value: -0.002242285714}
  - {name: gravity_gear2, dof: gear2.z, type: constant, value: -0.008408571429}
drives:
  - {name: motor, dof: rotor.theta, mode: torque, value: 8.054508178}
# Delayed feedback on the stage-1 DTE (table 4: tau_d = tau_v = T/9, T = 2 pi / w at the
# reference w = 0.26); disabled by default, gains g_d 0.3 (table 4 optimum), g_v 0.1.
feedback:
  - {name: delay_control, mesh: stage1, line: 0, displacement_gain: 0.3, velocity_gain: 0.1, displacement_delay: 2.685121926, velocity_delay: 2.685121926, enabled: false}
# Rigid-rolling speeds for w = 0.26 and a torsional static pre-deflection (in contact).
# Another w: scale every theta velocity by w / 0.26 (see the doc).
initial_conditions:
  rotor.theta: {position: 7.897289378e-05, velocity: 0.013}
  pinion1.theta: {position: 0, velocity: 0.013}
  gear1.theta: {position: -0.002780660922, velocity: 0.004561403509}
  pinion2.theta: {position: -0.002893197295, velocity: 0.004561403509}
  gear2.theta: {position: -0.00448966508, velocity: 0.001520467836}
solver: {method: rk4, steps_per_mesh_period: 384}
