# Stamped per-joint command for the simulated wheels (and other actuated joints).
# The simulator holds the last valid command (zero-order hold) until it is older than its
# command_timeout (sim time), then applies zero effort / zero voltage.

# Meaning of `values`.
uint8 EFFORT = 0   # wheel torques at the wheel axle, after the gearbox [N·m]
uint8 VOLTAGE = 1  # motor terminal voltages [V] (robots configured with actuator: dc_motor)

# stamp: sim time the command was issued (zero = "now", on arrival). frame_id is unused.
std_msgs/Header header

# EFFORT or VOLTAGE; a mode the robot's actuators do not take is rejected.
uint8 mode

# Joint names, as in the robot's config (e.g. left_wheel_joint, right_wheel_joint).
# Empty: `values` are in the robot's configured joint order.
string[] joint_names

# One value per joint [N·m or V, per `mode`]. Non-finite values reject the whole message.
float64[] values
