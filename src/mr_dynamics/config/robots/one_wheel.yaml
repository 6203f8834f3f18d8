# One-wheel robot with an internal reaction wheel (IJSETR 2015 paper, seed 002; reference §9.2):
# a thin disk M = 1.81 kg, R = 0.215 m (I_D = M R²/4, J_D = M R²/2), a 1.0 kg carrier at its
# centre (inertias 1e-3 kg·m², assumed) and a 0.5 kg reaction wheel of radius 0.065 m about the
# roll axis (J_w = m r²/2, I_w = m r²/4; the paper's 0.65 m cannot fit). Upright rolling is
# self-stable above 4.39 rad/s (0.94 m/s); the cmd_vel bridge balances it with an LQR.
/**:
  ros__parameters:
    model:
      kind: one_wheel
      wheel_radius: 0.215
      wheel_mass: 1.81
      wheel_diametral_inertia: 0.020917
      wheel_axial_inertia: 0.041834
      carrier_mass: 1.0
      carrier_roll_inertia: 1.0e-3
      carrier_pitch_inertia: 1.0e-3
      carrier_yaw_inertia: 1.0e-3
      rotor_mass: 0.5
      rotor_inertia: 1.05625e-3
      rotor_transverse_inertia: 5.28125e-4
      rolling_resistance: 0.0        # the paper's frictionless case; 0.015 on concrete falls in 7.7 s
      friction_smoothing: 0.05
      drive_torque_limit: 2.0
      reaction_torque_limit: 2.0
    joints: [wheel_joint, reaction_wheel_joint]
