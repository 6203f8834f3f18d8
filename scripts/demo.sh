#!/usr/bin/env bash
# A first look: set up if needed, run the simulator and the cmd_vel bridge in real time (the
# slipping diff drive of config/robots/diff_drive_slip.yaml, so that odometry drifts), record
# everything to a bag, drive a figure-eight through cmd_vel for about 16 s of sim time, stop the
# recorder, plot the run and print where the bag and the figures are. About half a minute.
# Usage: scripts/demo.sh [robot.yaml] [OUTPUT_DIR]
#   OUTPUT_DIR defaults to demo_output/<timestamp>; the bag goes to OUTPUT_DIR/bag (which must
#   not exist), the figures to OUTPUT_DIR/figures, the nodes' logs to OUTPUT_DIR/logs.
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
mr_setup
robot="$MR_ROOT/config/robots/diff_drive_slip.yaml"
if [[ "${1:-}" == *.yaml ]]; then robot=$(realpath "$1"); shift; fi
out=$(realpath -m "${1:-$MR_ROOT/demo_output/$(date +%Y%m%d-%H%M%S)}")
cd "$MR_ROOT"
if [[ -e "$out/bag" ]]; then mr_log "$out/bag exists already: choose another OUTPUT_DIR"; exit 2; fi
bin="$MR_ROOT/install/mr_dynamics/lib/mr_dynamics"
mkdir -p "$out/logs"
# Its own DDS domain, on this machine only: nothing else running here sees the demo, nor it them.
export ROS_DOMAIN_ID=$((100 + RANDOM % 100)) ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

started=()
stop_all() {  # SIGINT to whatever is still running, then SIGKILL after 5 s
  local pid
  for pid in "${started[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
  for _ in $(seq 50); do
    local alive=0
    for pid in "${started[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [[ $alive == 0 ]] && return 0
    sleep 0.1
  done
  for pid in "${started[@]}"; do kill -KILL "$pid" 2>/dev/null || true; done
}
trap stop_all EXIT
trap 'exit 130' INT TERM

start() {  # start NAME ARGS...: run lib/mr_dynamics/NAME in the background, logging to logs/
  local name=$1; shift
  "$bin/$name" "$@" >"$out/logs/$name.log" 2>&1 &
  started+=($!)
}

mr_log "robot $robot; ROS_DOMAIN_ID=$ROS_DOMAIN_ID (localhost only); logs in $out/logs"
start simulator --ros-args --params-file "$robot" -p cmd_vel_bridge:=true \
  -p publish_limited_velocity:=true
start recorder -o "$out/bag" --use-sim-time -a
recorder=${started[-1]}

mr_log "driving a figure-eight through cmd_vel (about 16 s)"
# In the background, so that a signal reaches the traps at once (bash defers them otherwise).
python - <<'PY' &
"""Drive a figure-eight: one circle to the left, one to the right, timed in sim time."""
import math
import signal
import sys
import time

from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import rclpy
from rclpy.signals import SignalHandlerOptions

SPEED, TURN = 0.3, 0.8  # [m/s], [rad/s]: circles of radius 0.375 m
LOOP = 2.0 * math.pi / TURN  # [s] of sim time per circle
DISCOVERY_TIMEOUT = 30.0  # [s] of wall time

rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
for signum in (signal.SIGINT, signal.SIGTERM):  # stopped by the demo's trap: quietly
    signal.signal(signum, lambda *_: sys.exit(130))
node = rclpy.create_node('demo_figure_eight')
cmd_vel = node.create_publisher(Twist, 'cmd_vel', 10)
odom = []
node.create_subscription(Odometry, 'odom', odom.append, 10)
deadline = time.monotonic() + DISCOVERY_TIMEOUT
while not (cmd_vel.get_subscription_count() >= 2 and odom):  # the bridge and the recorder
    if time.monotonic() > deadline:
        sys.exit(f'demo: after {DISCOVERY_TIMEOUT:g} s, cmd_vel has '
                 f'{cmd_vel.get_subscription_count()} of 2 subscribers (bridge, recorder) and '
                 f'odom {"arrives" if odom else "does not arrive"}: see the logs')
    rclpy.spin_once(node, timeout_sec=0.1)


def sim_time():
    """Sim time [s] of the latest odometry."""
    return odom[-1].header.stamp.sec + odom[-1].header.stamp.nanosec * 1e-9


twist = Twist()
started = None  # sim time when the robot started moving: the circles are timed from there
while started is None or sim_time() < started + 2.0 * LOOP:
    twist.linear.x = SPEED
    twist.angular.z = TURN if started is None or sim_time() < started + LOOP else -TURN
    cmd_vel.publish(twist)  # about 20 Hz, like a teleop
    for _ in range(5):
        rclpy.spin_once(node, timeout_sec=0.01)
    if started is None and odom[-1].twist.twist.linear.x > 0.01:
        started = sim_time()
stop = sim_time() + 1.0
while sim_time() < stop:  # one second standing still, in the bag too
    cmd_vel.publish(Twist())
    rclpy.spin_once(node, timeout_sec=0.05)
p = odom[-1].pose.pose.position
print(f'[mr_dynamics] figure-eight done: odometry at x = {p.x:.2f} m, y = {p.y:.2f} m',
      file=sys.stderr)
rclpy.shutdown()
PY
started+=($!)
wait "${started[-1]}"

kill -INT "$recorder"
wait "$recorder" || { mr_log "the recorder failed: see $out/logs/recorder.log"; exit 1; }
mr_log "plotting the run"
"$bin/plot" "$out/bag" -o "$out/figures"
mr_log "bag:     $out/bag   (rosbag2, mcap: ros2 bag info reads it)"
mr_log "figures: $out/figures"
