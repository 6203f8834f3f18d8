# Four-mecanum-wheel base, 8 kg, r = 0.05 m wheels on a 0.40 m wheelbase and 0.36 m track
# (reference §6 defaults, the size of the common 100 mm mecanum-wheel kits; De Villiers & Bright
# 2010 for the model). Wheel + rotor inertia 3e-4 kg·m² (1.2e-4 wheel, 1.8e-4 reflected rotor),
# viscous 2e-3 N·m·s/rad per wheel (assumed; identify per robot). 2 N·m per wheel: a typical 12 V 1:30 gearmotor near stall.
/**:
  ros__parameters:
    model:
      kind: mecanum4
      mass: 8.0
      inertia: 0.25
      wheel_radius: 0.05
      wheelbase: 0.40
      wheel_separation: 0.36
      roller_angle: 0.7853981633974483
      wheel_inertia: 1.2e-4
      viscous_friction: 2.0e-3
      actuator: torque
      torque:
        effort_limit: 2.0
        reflected_inertia: 1.8e-4
    joints: [front_left_wheel_joint, front_right_wheel_joint, rear_left_wheel_joint,
             rear_right_wheel_joint]
