#!/usr/bin/env bash
# Runs the whole test suite: sets up the venv and workspace if needed, then pytest on test/.
# Extra arguments go to pytest (e.g. scripts/test.sh test/unit -k diff_drive). The run ends
# with the branch coverage of the pure layers (scripts/coverage.rc: models, actuators, friction,
# inertia, integrators, simulation, odometry, control, params, config); MR_COVERAGE=0 skips it.
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
mr_setup
cd "$MR_ROOT"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( (RANDOM % 90) + 10 ))}
mr_log "pytest with ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"
coverage=()
if [[ ${MR_COVERAGE:-1} != 0 ]]; then
  coverage=(--cov --cov-config="$MR_ROOT/scripts/coverage.rc" --cov-report=term)
fi
exec python -m pytest "${coverage[@]}" "${@:-test}"
