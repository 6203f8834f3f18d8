#!/usr/bin/env bash
# A shell (or one command) with everything a ROS script here needs: the project venv (rclpy),
# the built workspace (mr_dynamics, mr_dynamics_msgs, and tf2_msgs and simulation_interfaces
# unless an underlay provides them) and DDS discovery kept on this machine, on the same
# ROS_DOMAIN_ID as scripts/run.sh (0 unless you export another).
# Usage: scripts/shell.sh                  an interactive bash; exit to leave
#        scripts/shell.sh python drive.py  run one command in that environment
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
mr_setup
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}
if [[ $# -gt 0 ]]; then
  exec "$@"
fi
mr_log "ROS shell: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE; exit to leave"
exec bash --norc -i
