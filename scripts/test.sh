#!/usr/bin/env bash
# Runs the whole test suite: sets up the venv and workspace if needed, then pytest on test/.
# Extra arguments go to pytest (e.g. scripts/test.sh test/unit -k diff_drive).
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
mr_setup
cd "$MR_ROOT"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( (RANDOM % 90) + 10 ))}
mr_log "pytest with ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"
exec python -m pytest "${@:-test}"
