# The robot of diff_drive.yaml with slipping wheels (reference §3 defaults): small rubber wheels,
# c_κ = 10 and c_α = 8 /rad per unit load (assumed; identify on the robot), caster 0.20 m ahead
# of the axle, on dry concrete (μ = 0.75, C_rr = 0.015; reference §8.5). Set terrain-like values
# with friction_coefficient / rolling_resistance, e.g. ice: 0.1 / 0.015.
/**:
  ros__parameters:
    model:
      kind: diff_drive_slip
      mass: 4.0
      inertia: 0.0558
      wheel_radius: 0.05
      wheel_separation: 0.28
      cog_offset: 0.0255
      caster_offset: 0.20
      wheel_inertia: 3.75e-4         # bare wheel; the rotor's 9e-4 is torque.reflected_inertia
      viscous_friction: 5.0e-3
      rolling_resistance: 0.015
      friction_coefficient: 0.75
      longitudinal_stiffness: 10.0
      cornering_stiffness: 8.0
      slip_velocity_floor: 0.2
      actuator: torque
      torque:
        effort_limit: 2.88
        reflected_inertia: 9.0e-4
    joints: [left_wheel_joint, right_wheel_joint]
