# First-order velocity model (reference §8.6 defaults, unit gains: inputs are target v and omega).
/**:
  ros__parameters:
    model:
      kind: first_order
      linear_time_constant: 0.034
      linear_gain: 1.0
      angular_time_constant: 0.027
      angular_gain: 1.0
      linear_command_limit: 1.0      # target speed limits with unit gains [m/s, rad/s]
      angular_command_limit: 4.0
      wheel_radius: 0.05
      wheel_separation: 0.28
    joints: [left_wheel_joint, right_wheel_joint]
