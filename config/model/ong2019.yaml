# Planar 9-DOF, 18-muscle walker of Ong, Geijtenbeek, Hicks & Delp 2019 (PLoS Comput Biol
# 15(10):e1006993), the model of the kneeexo paper.
#
# Every number below is transcribed from the OpenSim 3 model file
# `gait9dof18musc_Thelen_20170320.osim` ("A planar reduced gait model with 9 degrees of freedom
# and 18 muscles by Ajay Seth. Adjusted by Carmichael Ong ...", CC BY 3.0), as stored in
# DiRussoAndrea/Spinal_controller @ ccf46fad3e6651a8daaca11d3967b88ab556ae12,
# import/models/gait9dof18musc_Thelen_20170320.osim — tag [DR] below. Other tags:
#   [SC]  tgeijten/scone-core @ 6a315db7 (Apache-2.0): SCONE models H0918M/H0918v3.
#   [OC]  opensim-org/opensim-core Thelen2003Muscle defaults.
#   [T03] Thelen DG 2003, J Biomech Eng 125:70-77 (muscle curve shapes).
#   [PAPER] the kneeexo paper (IEEE Access), section II.
# Frames follow OpenSim 3: x forward, y up, z to the right; each body's origin is at its
# proximal joint. Planar dynamics use x and y; z is kept for muscle path lengths (3-D
# distances between path points, as OpenSim computes them), so joint locations carry their z
# offset (hip 0.0835 m lateral of the pelvis origin) where [DR] has one.
#
# Units are in the key names (_m, _kg, _rad, _deg, _N ...). Sides: everything under
# `leg_bodies`, `leg_coordinates`, `muscles`, `joint_limits` and `contact.spheres` is written for
# the right leg and expanded to both legs; the left copy has z negated (as in [DR]).

name: ong2019
gravity_m_per_s2: 9.80665            # [DR] <gravity> 0 -9.80665 0
sides: [r, l]

# Generalized coordinates, in the order of the state vector q.
root_coordinates: [pelvis_tx, pelvis_ty, pelvis_tilt]   # [DR] PlanarJoint ground_pelvis
leg_coordinates: [hip_flexion, knee_angle, ankle_angle] # per side; OpenSim signs:
# hip_flexion + = flexion; knee_angle + = extension (flexion negative); ankle_angle + = dorsiflexion.

bodies:
  - name: pelvis                     # [DR] Body pelvis
    mass_kg: 11.777
    com_m: [-0.0707, 0.0]
    inertia_zz_kg_m2: 0.0579
    joint: {type: planar, parent: ground}
  - name: torso                      # [DR] Body torso (head, arms and trunk)
    mass_kg: 34.2366
    com_m: [-0.03, 0.32]
    inertia_zz_kg_m2: 1.4314
    # [DR] PinJoint back, coordinate lumbar_extension locked at -0.0872665 rad: a weld.
    joint: {type: weld, parent: pelvis, location_in_parent_m: [-0.1007, 0.0815],
            angle_rad: -0.0872665}
  - name: head                       # [DR] Body head: massless marker for head stability
    mass_kg: 0.0
    com_m: [0.0, 0.0]
    inertia_zz_kg_m2: 0.0
    joint: {type: weld, parent: torso, location_in_parent_m: [0.0, 0.55]}

leg_bodies:
  - name: femur                      # [DR] Body femur_r
    mass_kg: 9.3014
    com_m: [0.0, -0.17]
    inertia_zz_kg_m2: 0.1412
    joint: {type: pin, parent: pelvis, location_in_parent_m: [-0.0707, -0.0661, 0.0835],
            coordinate: hip_flexion}
  - name: tibia                      # [DR] Body tibia_r
    mass_kg: 3.7075
    com_m: [0.0, -0.1867]
    inertia_zz_kg_m2: 0.0511
    # [DR] CustomJoint knee_r: rotation about z = knee_angle; the tibia origin translates in
    # the femur frame along natural cubic splines ("SimmSpline") of knee_angle
    # (Yamaguchi & Zajac 1989 knee kinematics), which shape the knee moment arms.
    joint:
      type: pin
      parent: femur
      coordinate: knee_angle
      location_in_parent_m: [0.0, -0.396]   # used only when translation is switched off
      translation:
        x: {knots_rad: [-2.0944, -1.74533, -1.39626, -1.0472, -0.698132, -0.349066, -0.174533,
                        0.197344, 0.337395, 0.490178, 1.52146, 2.0944],
            values_m: [-0.0032, 0.00179, 0.00411, 0.0041, 0.00212, -0.001, -0.0031, -0.005227,
                       -0.005435, -0.005574, -0.005435, -0.00525]}
        y: {knots_rad: [-2.0944, -1.22173, -0.523599, -0.349066, -0.174533, 0.159149, 2.0944],
            values_m: [-0.4226, -0.4082, -0.399, -0.3976, -0.3966, -0.395264, -0.396]}
  - name: talus                      # [DR] Body talus_r
    mass_kg: 0.1
    com_m: [0.0, 0.0]
    inertia_zz_kg_m2: 0.001
    joint: {type: pin, parent: tibia, location_in_parent_m: [0.0, -0.43],
            coordinate: ankle_angle}
  - name: calcn                      # [DR] Body calcn_r; WeldJoint subtalar_r
    mass_kg: 1.25
    com_m: [0.1, 0.03]
    inertia_zz_kg_m2: 0.0041
    joint: {type: weld, parent: talus, location_in_parent_m: [-0.04877, -0.04195, 0.00792]}
  - name: toes                       # [DR] Body toes_r; WeldJoint mtp_r
    mass_kg: 0.2166
    com_m: [0.0346, 0.006]
    inertia_zz_kg_m2: 0.0001
    joint: {type: weld, parent: calcn, location_in_parent_m: [0.1788, -0.002, 0.00108]}

# Passive joint-limit ("ligament") torques: [DR] CoordinateLimitForce HipLimit/KneeLimit/
# AnkleLimit (same on both sides). Stiffness ramps smoothly from 0 to its value over the
# transition width beyond each limit (OpenSim CoordinateLimitForce); damping acts in the
# same region, scaled by the same ramp.
joint_limits:
  - {coordinate: hip_flexion, lower_deg: -30.0, upper_deg: 120.0, stiffness_Nm_per_deg: 20.0,
     damping_Nm_s_per_deg: 0.25, transition_deg: 10.0}
  - {coordinate: knee_angle, lower_deg: -140.0, upper_deg: 0.0, stiffness_Nm_per_deg: 20.0,
     damping_Nm_s_per_deg: 0.25, transition_deg: 10.0}
  - {coordinate: ankle_angle, lower_deg: -40.0, upper_deg: 20.0, stiffness_Nm_per_deg: 20.0,
     damping_Nm_s_per_deg: 0.25, transition_deg: 10.0}

# Hill-type muscle-tendon units, [DR] Thelen2003Muscle entries (right side). Curve shape
# constants absent from [DR] take Thelen 2003 / OpenSim defaults (see `muscle_model`).
muscle_model:
  activation_time_constant_s: 0.010      # [DR] activation_time_constant; [PAPER] eq. (4)
  deactivation_time_constant_s: 0.040    # [DR] deactivation_time_constant; [PAPER] text
  max_contraction_velocity_lopt_per_s: 15.0  # [DR] max_contraction_velocity; [PAPER]
  active_force_length_width: 0.45        # [T03] gamma (KshapeActive), OpenSim default [OC]
  force_velocity_curvature: 0.25         # [T03] Af, OpenSim default [OC]
  max_eccentric_force: 1.8               # [T03] Flen = 1.8 (older OpenSim default [OC])
  fiber_damping: 0.1                     # Millard 2012 damping (OpenSim default [OC])
  min_activation: 0.01                   # [OC] Thelen/Millard minimum_activation
  max_pennation_angle_rad: 1.4706289     # acos(0.1), [OC] Thelen max pennation
  default_passive_shape: 5.0             # [T03] kPE (KshapePassive) default [OC]
  default_passive_strain: 0.6            # [T03] e0M (FmaxMuscleStrain) default [OC]

muscles:
  # name / abbreviation (paper), Fmax [N], lopt [m], lts [m], pennation at lopt [rad],
  # tendon strain at Fmax, passive strain and shape (when set in [DR]); path points
  # (body, [x, y, z] in the body frame [m]); `active_range` = ConditionalPathPoint,
  # `moving` = MovingPathPoint (natural cubic splines of a coordinate, replacing x and y).
  - name: hamstrings
    abbreviation: HAMS
    max_isometric_force_N: 4105.465574
    optimal_fiber_length_m: 0.069
    tendon_slack_length_m: 0.349
    pennation_angle_rad: 0.26179939
    tendon_strain_at_max_force: 0.049
    passive_strain_at_max_force: 0.8
    path:
      - {body: pelvis, location_m: [-0.1192, -0.09747, 0.07151]}
      - {body: tibia, location_m: [-0.0348, -0.03519, -0.01891],
         active_range: {coordinate: knee_angle, range_rad: [-0.558505, 0.174533]}}
      - {body: tibia, location_m: [-0.027, -0.04771, -0.01957]}
  - name: bifemsh
    abbreviation: BFSH
    max_isometric_force_N: 557.11475409836
    optimal_fiber_length_m: 0.11
    tendon_slack_length_m: 0.117
    pennation_angle_rad: 0.40142573
    tendon_strain_at_max_force: 0.049
    path:
      - {body: femur, location_m: [0.005, -0.2111, 0.0234]}
      - {body: tibia, location_m: [-0.0301, -0.036, 0.02943]}
      - {body: tibia, location_m: [-0.0234, -0.0563, 0.0343]}
  - name: glut_max
    abbreviation: GMAX
    max_isometric_force_N: 3337.583607
    optimal_fiber_length_m: 0.157
    tendon_slack_length_m: 0.048
    pennation_angle_rad: 0.0
    tendon_strain_at_max_force: 0.049
    path:
      - {body: pelvis, location_m: [-0.1349, 0.0176, 0.0563]}
      - {body: pelvis, location_m: [-0.1376, -0.052, 0.0914]}
      - {body: femur, location_m: [-0.0426, -0.053, 0.0293]}
      - {body: femur, location_m: [-0.0156, -0.1016, 0.0419]}
  - name: iliopsoas
    abbreviation: ILPSO
    max_isometric_force_N: 2697.344262
    optimal_fiber_length_m: 0.117
    tendon_slack_length_m: 0.130
    pennation_angle_rad: 0.13962634
    tendon_strain_at_max_force: 0.049
    path:
      - {body: pelvis, location_m: [-0.0647, 0.0887, 0.0289]}
      - {body: pelvis, location_m: [-0.0238, -0.057, 0.0759]}
      - {body: pelvis, location_m: [-0.0288, -0.0805, 0.0816],
         active_range: {coordinate: hip_flexion, range_rad: [-1.5708, 0.785398]}}
      - {body: femur, location_m: [0.0016, -0.0507, 0.0038]}
      - {body: femur, location_m: [-0.0188, -0.0597, 0.0104]}
  - name: rect_fem
    abbreviation: RF
    max_isometric_force_N: 2191.74098360656
    optimal_fiber_length_m: 0.076
    tendon_slack_length_m: 0.346
    pennation_angle_rad: 0.08726646
    tendon_strain_at_max_force: 0.049
    passive_strain_at_max_force: 1.0
    passive_shape: 9.0
    path:
      - {body: pelvis, location_m: [-0.0295, -0.0311, 0.0968]}
      - {body: femur, location_m: [0.0334, -0.403, 0.0019],
         active_range: {coordinate: knee_angle, range_rad: [-2.61799, -1.45997]}}
      - body: tibia
        location_m: [0.0617576, 0.020984, 0.0014]
        moving:
          coordinate: knee_angle
          knots_rad: &patella_knots [-2.0944, -1.99997, -1.5708, -1.45752, -1.39626, -1.0472,
                                     -0.698132, -0.526391, -0.349066, -0.174533, 0.0,
                                     0.00017453, 0.00034907, 0.0279253, 0.0872665, 0.174533,
                                     2.0944]
          x_m: [0.0155805, 0.0179938, 0.0275081, 0.0296564, 0.0307615, 0.0365695, 0.0422074,
                0.0450902, 0.048391, 0.0534299, 0.0617576, 0.0617669, 0.0617762, 0.0633083,
                0.066994, 0.0733035, 0.0573481]
          y_m: [0.0234116, 0.0237613, 0.0251141, 0.0252795, 0.0253146, 0.0249184, 0.0242373,
                0.0238447, 0.0234197, 0.0227644, 0.020984, 0.0209814, 0.0209788, 0.0205225,
                0.0191754, 0.0159554, -0.0673774]
  - name: vasti
    abbreviation: VAS
    max_isometric_force_N: 9593.95082
    optimal_fiber_length_m: 0.099
    tendon_slack_length_m: 0.102
    pennation_angle_rad: 0.05235988
    tendon_strain_at_max_force: 0.049
    passive_strain_at_max_force: 1.0
    passive_shape: 9.0
    path:
      - {body: femur, location_m: [0.029, -0.1924, 0.031]}
      - {body: femur, location_m: [0.0335, -0.2084, 0.0285]}
      - {body: femur, location_m: [0.0343, -0.403, 0.0055],
         active_range: {coordinate: knee_angle, range_rad: [-2.61799, -1.42]}}
      - body: tibia
        location_m: [0.0554632, 0.0252923, 0.0018]
        moving:
          coordinate: knee_angle
          knots_rad: *patella_knots
          x_m: [0.0082733, 0.0106866, 0.0202042, 0.022353, 0.0234583, 0.0292715, 0.0349465,
                0.037871, 0.0412569, 0.0465287, 0.0554632, 0.0554735, 0.0554837, 0.0571717,
                0.061272, 0.0684368, 0.0648818]
          y_m: [0.025599, 0.0259487, 0.0273124, 0.0274796, 0.0275151, 0.0271363, 0.0265737,
                0.0263073, 0.0261187, 0.0260129, 0.0252923, 0.0252911, 0.0252898, 0.0250526,
                0.0242191, 0.0218288, -0.0685706]
  - name: gastroc
    abbreviation: GAS
    max_isometric_force_N: 4690.57377
    optimal_fiber_length_m: 0.051
    tendon_slack_length_m: 0.384
    pennation_angle_rad: 0.29670597
    tendon_strain_at_max_force: 0.1
    path:
      - {body: femur, location_m: [-0.019, -0.3929, -0.0235]}
      - {body: femur, location_m: [-0.03, -0.4022, -0.0258],
         active_range: {coordinate: knee_angle, range_rad: [-0.785398, 0.174533]}}
      - {body: calcn, location_m: [0.0, 0.031, -0.0053]}
  - name: soleus
    abbreviation: SOL
    max_isometric_force_N: 7924.996721
    optimal_fiber_length_m: 0.044
    tendon_slack_length_m: 0.244
    pennation_angle_rad: 0.43633231
    tendon_strain_at_max_force: 0.1
    path:
      - {body: tibia, location_m: [-0.0024, -0.1533, 0.0071]}
      - {body: calcn, location_m: [0.0, 0.031, -0.0053]}
  - name: tib_ant
    abbreviation: TA
    max_isometric_force_N: 2116.818162
    optimal_fiber_length_m: 0.068
    tendon_slack_length_m: 0.238
    pennation_angle_rad: 0.08726646
    tendon_strain_at_max_force: 0.049
    path:
      - {body: tibia, location_m: [0.0179, -0.1624, 0.0115]}
      - {body: tibia, location_m: [0.0329, -0.3951, -0.0177]}
      - {body: calcn, location_m: [0.1166, 0.0178, -0.0305]}

# Foot-ground contact: [DR] HuntCrossleyForce foot_r/foot_l between ContactHalfSpace
# `platform` (ground, y = 0) and three spheres per foot, computed as Simbody's
# HuntCrossleyForce does (kneeexo/model/contact.py): each material's stiffness k is stored as
# k^(2/3); two materials in contact act with s = s1 s2 / (s1 + s2) of those stored values and
# the Hertz force 4/3 s d sqrt(R s d). The [DR] model lists the platform and the six spheres in
# one ContactParameters set, so ground and foot share every value below. Stiffness 5e5 Pa is
# the model's own value (the paper's model, Ong et al. 2019, as re-implemented in [DR]); it is
# soft: a heel sphere (R = 0.05 m) carries 52.7 N at 1 cm and would need 5.8 cm to carry body
# weight alone; in quiet standing the six spheres sink by 19-21 mm (docs/contact.md gives
# every sphere's static and peak walking penetration). SCONE's H0918v3 uses 5e6 Pa on spheres of R = 0.03 m instead;
# it is not the paper's model, so it is not used here.
contact:
  ground:                              # [DR] ContactHalfSpace platform
    stiffness_Pa: 5.0e5                # [DR] stiffness
    dissipation_s_per_m: 1.0           # [DR] dissipation
    static_friction: 0.8               # [DR]
    dynamic_friction: 0.8              # [DR]
    viscous_friction_s_per_m: 0.0      # [DR]
  foot:                                # [DR] ContactSpheres r_heel, r_toe1, r_toe2 (and l_*)
    stiffness_Pa: 5.0e5                # [DR] stiffness
    dissipation_s_per_m: 1.0           # [DR] dissipation
    static_friction: 0.8               # [DR]
    dynamic_friction: 0.8              # [DR]
    viscous_friction_s_per_m: 0.0      # [DR]
  transition_velocity_m_per_s: 0.1     # [DR] transition_velocity
  spheres:
    - {name: heel, body: calcn, location_m: [0.03, 0.02, 0.0], radius_m: 0.05}
    - {name: toe1, body: toes, location_m: [0.02, -0.005, -0.026], radius_m: 0.025}
    - {name: toe2, body: toes, location_m: [0.02, -0.005, 0.026], radius_m: 0.025}

# Initial state of the walking simulations: [DR] initializations/f0918_init_walk_20170205.sto
# (one row, t = 8.982 s; transcribed in ../shared FACTS.md section 1.8). Angles [rad],
# translations [m], speeds [rad/s] or [m/s]. pelvis_ty is re-placed by the simulation so
# that the lowest contact sphere touches the ground (see kneeexo.sim.initial).
initial_state:
  positions:
    pelvis_tilt: -0.169058
    pelvis_tx: 0.0
    pelvis_ty: 0.894461
    hip_flexion_r: 0.444137
    knee_angle_r: -0.325476
    ankle_angle_r: 0.233562
    hip_flexion_l: 0.374038
    knee_angle_l: -1.26776
    ankle_angle_l: -0.0238581
  speeds:
    pelvis_tilt: -0.0178688
    pelvis_tx: 1.25
    pelvis_ty: 0.196707
    hip_flexion_r: -1.30624
    knee_angle_r: 0.0218232
    ankle_angle_r: 0.62793
    hip_flexion_l: 3.54846
    knee_angle_l: -2.31369
    ankle_angle_l: 0.59137
