# The robot of diff_drive.yaml driven by its DC gearmotors (voltages in, reference §8.2 motor:
# R_a = 2 Ω, K_t = K_e = 0.02, J_m = 1e-6 kg·m², b_m = 1e-6, N = 30, η = 0.8, 12 V supply).
# The wheel inertia is the bare wheel's (3.75e-4); the model adds N²·J_m = 9e-4 for the rotor.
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
      rolling_resistance: 0.015
      actuator: dc_motor
      motor:
        armature_resistance: 2.0
        armature_inductance: 0.0     # quasi-static current: L/R = 0.5 ms is stiff at dt = 1 ms
        torque_constant: 0.02
        back_emf_constant: 0.02
        rotor_inertia: 1.0e-6
        viscous_damping: 1.0e-6
        gear_ratio: 30.0
        gear_efficiency: 0.8
        voltage_limit: 12.0
    joints: [left_wheel_joint, right_wheel_joint]
