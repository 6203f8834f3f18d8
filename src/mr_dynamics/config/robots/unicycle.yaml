# Kinematic unicycle with the wheel geometry of diff_drive.yaml (inputs: v [m/s], omega [rad/s]).
/**:
  ros__parameters:
    model:
      kind: unicycle
      wheel_radius: 0.05
      wheel_separation: 0.28
      max_linear_velocity: 1.0
      max_angular_velocity: 4.0
    joints: [left_wheel_joint, right_wheel_joint]
