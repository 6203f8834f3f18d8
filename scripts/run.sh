#!/usr/bin/env bash
# Main job: set up (venv, workspace) if needed, then run the default live simulation: the
# differential-drive robot of config/robots/diff_drive.yaml in real time, with the cmd_vel
# bridge, so that teleop or Nav2 can drive it on /cmd_vel (geometry_msgs/Twist) at once.
# Usage: scripts/run.sh [robot.yaml] [ROS arguments for both nodes, e.g. -p mode:=fast]
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
mr_setup
cd "$MR_ROOT"
robot="$MR_ROOT/config/robots/diff_drive.yaml"
if [[ "${1:-}" == *.yaml ]]; then robot=$(realpath "$1"); shift; fi
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}
mr_log "robot $robot; ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
mr_log "drive it: publish geometry_msgs/Twist on /cmd_vel; Ctrl-C stops both nodes"
bin="$MR_ROOT/install/mr_dynamics/lib/mr_dynamics"
"$bin/simulator" --ros-args --params-file "$robot" "$@" &
sim=$!
"$bin/cmd_vel_bridge" --ros-args --params-file "$robot" "$@" &
bridge=$!
trap 'kill -INT $sim $bridge 2>/dev/null' INT TERM
set +e
wait -n $sim $bridge
status=$?
kill -INT $sim $bridge 2>/dev/null
wait $sim $bridge 2>/dev/null
exit $status
