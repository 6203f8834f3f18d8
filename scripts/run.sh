#!/usr/bin/env bash
# Main job: set up (venv, workspace) if needed, then run the default live simulation: the
# differential-drive robot of config/robots/diff_drive.yaml in real time, with the cmd_vel
# bridge hosted in the simulator's process (ticked with its steps), so that teleop or Nav2 can
# drive it on /cmd_vel (geometry_msgs/Twist) at once.
# Usage: scripts/run.sh [robot.yaml] [ROS arguments of the simulator and its bridge, e.g.
#        -p mode:=fast -p cmd_vel_timeout:=1.0]
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
mr_setup
cd "$MR_ROOT"
robot="$MR_ROOT/config/robots/diff_drive.yaml"
if [[ "${1:-}" == *.yaml ]]; then robot=$(realpath "$1"); shift; fi
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}
mr_log "robot $robot; ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
mr_log "drive it: publish geometry_msgs/Twist on /cmd_vel; Ctrl-C stops it"
bin="$MR_ROOT/install/mr_dynamics/lib/mr_dynamics"
"$bin/simulator" --ros-args --params-file "$robot" -p cmd_vel_bridge:=true "$@" &
sim=$!
trap 'kill -INT $sim 2>/dev/null' INT TERM
set +e
wait $sim
status=$?
kill -INT $sim 2>/dev/null
wait $sim 2>/dev/null
exit $status
