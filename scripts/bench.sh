#!/usr/bin/env bash
# Runs a benchmark script in the set-up environment (own ROS domain, loopback discovery).
# Usage: scripts/bench.sh benchmarks/bench_simulator.py [--duration 60 --repeats 3]
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"
mr_setup
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( (RANDOM % 90) + 10 ))}
exec python "$@"
