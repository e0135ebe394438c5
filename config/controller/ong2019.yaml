# Reflex gait-state controller of Ong et al. 2019 (PLoS Comput Biol 15(10):e1006993, Fig. 3),
# structure as re-implemented for SCONE in DiRussoAndrea/Spinal_controller @ ccf46fad,
# ong_controller/ong_2019.scone (transcribed in ../shared FACTS.md section 2.3; the file itself
# has no licence and is not copied). States: ES early stance, MS mid stance, PS pre-swing,
# S swing, LP landing preparation. Both legs share parameters (symmetric).
#
# Law kinds: constant (C0), force (KF on F/Fmax of the source), length (KL, L0 on lM/lopt),
# velocity (KV on vM/(vmax lopt)), pd (KP, KV, P0 on the pelvis tilt and its rate).
# `positive: true` = the term is max(0, .) (SCONE allow_neg = 0).
# Parameter names follow SCONE: S<mask>.<target>[-<source>].<symbol>, mask bits
# LP S PS MS ES (S00011 = ES + MS).
name: ong2019
# Neural delay by the most proximal joint the sensed muscle crosses (kneeexo issue spec;
# [DR] uses the same 5/10/20 ms, 40 ms for SOL->TA, 5 ms for the pelvis PD).
delay_by_joint_s: {hip: 0.005, knee: 0.010, ankle: 0.020}
pd_delay_s: 0.005
most_proximal_joint:
  {hamstrings: hip, glut_max: hip, iliopsoas: hip, rect_fem: hip, vasti: knee, bifemsh: knee,
   gastroc: knee, soleus: ankle, tib_ant: ankle}
excitation_range: [0.01, 1.0]   # the muscles' minimum activation .. full excitation
laws:
  - {states: [ES, MS], target: all, law: constant}
  - {states: [PS], target: all, law: constant}
  - {states: [S, LP], target: all, law: constant}
  - {states: [ES, MS, PS], target: tib_ant, law: length, positive: true}
  - {states: [S], target: tib_ant, law: length, positive: true}
  - {states: [LP], target: tib_ant, law: length, positive: true}
  - {states: [ES, MS, PS, S, LP], target: tib_ant, source: soleus, law: force}
  - {states: [ES, MS], target: hamstrings, law: length, positive: true}
  - {states: [ES, MS], target: hamstrings, law: velocity, positive: true}
  - {states: [ES, MS], target: glut_max, law: length, positive: true}
  - {states: [ES, MS], target: glut_max, law: velocity, positive: true}
  - {states: [ES, MS], target: vasti, law: length, positive: true}
  - {states: [ES, MS], target: vasti, law: velocity, positive: true}
  - {states: [MS, PS], target: soleus, law: force, positive: true}
  - {states: [MS, PS], target: gastroc, law: force, positive: true}
  - {states: [ES, MS], target: hamstrings, law: pd}
  - {states: [ES, MS], target: glut_max, law: pd}
  - {states: [ES, MS], target: iliopsoas, law: pd}
  - {states: [PS], target: iliopsoas, law: length, positive: true}
  - {states: [PS], target: rect_fem, law: length, positive: true}
  - {states: [S], target: bifemsh, law: length, positive: true}
  - {states: [S], target: iliopsoas, law: length, positive: true}
  - {states: [LP], target: iliopsoas, law: length, positive: true}
  - {states: [LP], target: hamstrings, law: length, positive: true}
  - {states: [LP], target: glut_max, law: length, positive: true}
  - {states: [LP], target: vasti, law: length, positive: true}
