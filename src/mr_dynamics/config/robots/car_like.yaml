# 1:10 scale rear-drive, front-steer car (F1TENTH class: 3 kg, 0.26 m wheelbase, r = 0.05 m;
# reference §4 defaults). Cornering stiffness 100 N/rad per axle and μ = 0.8 are assumed for
# small foam tyres (identify per car); the steering servo is a first-order lag of 80 ms with
# a 0.4 rad limit; the drive is limited to 0.5 N·m at the wheel.
/**:
  ros__parameters:
    model:
      kind: car_like
      mass: 3.0
      inertia: 0.06
      wheelbase: 0.26
      cog_offset: 0.13
      wheel_radius: 0.05
      wheel_inertia: 5.5e-5          # driven wheels; with the drivetrain's 4.5e-5, 1e-4 in all
      front_cornering_stiffness: 100.0
      rear_cornering_stiffness: 100.0
      friction_coefficient: 0.8
      rolling_resistance: 0.01
      steering_time_constant: 0.08
      steering_gain: 0.4
      max_steering_angle: 0.4
      blend_speed_low: 0.3
      blend_speed_high: 0.8
      actuator: torque
      torque:
        effort_limit: 0.5
        reflected_inertia: 4.5e-5
    joints: [rear_wheel_joint, front_steering_joint]
