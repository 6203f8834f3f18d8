# True state of one simulated robot at one simulation step (ground truth, not odometry).

# stamp: sim time (steps × dt); frame_id: the world frame the pose is expressed in.
std_msgs/Header header
# Body frame the twist is expressed in (e.g. base_link).
string child_frame_id

# Model kind, as given to mr_dynamics.models.create (e.g. diff_drive).
string model_kind
# Number of integration steps since the last reset.
uint64 step

# Pose of the body frame in the world frame [m, unit quaternion]. Planar robots have z = 0
# and a yaw-only orientation; robots that lean (one_wheel) use the full 3-D orientation.
geometry_msgs/Pose pose
# Body-frame twist: linear [m/s] (x forward, y left, z up), angular [rad/s].
geometry_msgs/Twist twist
# Body-frame acceleration: linear [m/s²], angular [rad/s²].
geometry_msgs/Accel accel

# Per-wheel data, in the order of joint_names (the model's wheel joints).
string[] joint_names
float64[] wheel_position     # unwrapped wheel angle [rad]
float64[] wheel_velocity     # wheel spin rate [rad/s], positive when rolling the robot forward
float64[] wheel_effort       # torque applied at the wheel axle [N·m]
float64[] motor_voltage      # applied motor voltage [V]; empty without DC motors
float64[] motor_current      # motor armature current [A]; empty without DC motors
float64[] slip_ratio         # longitudinal slip (rω − v)/max(|rω|, |v|) [1]; empty without slip
float64[] slip_angle         # lateral slip angle [rad]; empty without slip
geometry_msgs/Vector3[] contact_force  # tyre force on the body at each contact, body frame [N]; empty without slip

# Total kinetic energy [J] and power dissipated by friction and slip [W].
float64 kinetic_energy
float64 dissipated_power

# The raw model state vector, in the order of state_names (units per name).
string[] state_names
float64[] state
