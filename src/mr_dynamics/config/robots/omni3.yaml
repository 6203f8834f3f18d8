# Three-wheel omnidirectional robot of RoboCup small-size class: 3 kg, wheels r = 0.03 m at
# D = 0.15 m, 120° apart with wheel 1 on +x (Kalmar-Nagy, D'Andrea & Ganguly 2004; Watanabe 1998;
# reference §5 defaults). Wheel + rotor inertia 2e-4 kg·m² (1.1e-4 wheel, 9e-5 reflected rotor),
# viscous 1e-3 N·m·s/rad (assumed).
# 0.5 N·m per wheel: a small 1:19 gearmotor (Kalmar-Nagy's N = 19).
/**:
  ros__parameters:
    model:
      kind: omni3
      mass: 3.0
      inertia: 0.05
      wheel_radius: 0.03
      robot_radius: 0.15
      wheel_angles: [0.0, 2.0943951023931953, 4.1887902047863905]
      wheel_inertia: 1.1e-4
      viscous_friction: 1.0e-3
      actuator: torque
      torque:
        effort_limit: 0.5
        reflected_inertia: 9.0e-5
    joints: [wheel_1_joint, wheel_2_joint, wheel_3_joint]
