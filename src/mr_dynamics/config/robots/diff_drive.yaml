# Small indoor differential-drive robot (reference §2 defaults: a 0.30 x 0.25 m, 3.4 kg chassis,
# two 0.3 kg, r = 0.05 m wheels on a 0.28 m track, CoM 25.5 mm ahead of the axle, 30:1 gearmotors).
# Lumped with mr_dynamics.inertia.lump_diff_drive: m = 4.0 kg, I_G = 0.0558 kg·m²; bare wheel
# 3.75e-4 kg·m², plus the rotor reflected by the torque actuator, 30²·1e-6 = 9e-4 (I_0 = 1.275e-3).
/**:
  ros__parameters:
    model:
      kind: diff_drive
      mass: 4.0
      inertia: 0.0558
      wheel_radius: 0.05
      wheel_separation: 0.28
      cog_offset: 0.0255
      wheel_inertia: 3.75e-4
      viscous_friction: 5.0e-3
      coulomb_friction: 0.0
      rolling_resistance: 0.015      # dry concrete (reference §8.5)
      friction_smoothing: 0.05
      actuator: torque
      torque:
        effort_limit: 2.88           # the gearmotor's stall torque at 12 V (reference §8.2)
        reflected_inertia: 9.0e-4    # its rotor, N²·J_m
    joints: [left_wheel_joint, right_wheel_joint]
