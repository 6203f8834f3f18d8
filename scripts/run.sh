#!/usr/bin/env bash
# Main job: set up (venv, workspace) if needed, then run the default live simulation:
# the differential-drive robot of config/robots/diff_drive.yaml in real time.
# Extra arguments are passed to the simulator as ROS arguments, e.g.
#   scripts/run.sh -p mode:=fast --params-file config/robots/diff_drive_dc_motor.yaml
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
mr_setup
cd "$MR_ROOT"
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}
mr_log "ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
exec "$MR_ROOT/install/mr_dynamics/lib/mr_dynamics/simulator" --ros-args \
  --params-file "$MR_ROOT/config/robots/diff_drive.yaml" "$@"
