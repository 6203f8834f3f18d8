#!/usr/bin/env python3
# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Batch benchmark: robot-steps per second of ``batch.Batch`` for diff drives, per fleet size.

    scripts/bench.sh benchmarks/bench_batch.py [--sizes 1 10 100 300 1000 --repeats 3]

N ``diff_drive`` robots (config/robots/diff_drive.yaml, masses spread ±20 %, so each has its
own parameters), RK4 at dt = 1 ms, driving from rest with their own torques; friction on (the
robot file's rolling resistance, tanh through libm) and off; and creeping: torques below the
breakaway torque, so that every wheel stays on the tanh ramp, where each tanh is libm's,
element by element (the worst case: driving, the wheels soon pass the ramp, and there the
friction is ±level without a tanh). One core (the loop is numpy).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time

import numpy as np

from mr_dynamics import batch, config, models

ROBOT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config',
                     'robots', 'diff_drive.yaml')
DT = 1e-3


def fleet(size: int, friction: bool) -> batch.Batch:
    """``size`` diff drives of the robot file, masses spread, friction on or off."""
    base, _ = config.load_robot(ROBOT)
    params = base.params if friction else dataclasses.replace(
        base.params, rolling_resistance=0.0, coulomb_friction=0.0)
    return batch.Batch([models.DiffDrive(dataclasses.replace(params, mass=float(mass)))
                        for mass in np.linspace(0.8, 1.2, size) * params.mass])


#: Wheel torques [N·m]: driving, and creeping (below the breakaway, 0.012 to 0.018 N·m here).
DRIVING, CREEPING = (0.05, 0.06), (0.008, 0.01)


def robot_steps_per_second(group: batch.Batch, steps: int, torque: tuple[float, float]
                           ) -> float:
    """Robot-steps per second of ``group.simulate`` from rest over ``steps`` steps."""
    torques = np.column_stack([np.full(group.size, torque[0]), np.full(group.size, torque[1])])
    start = time.perf_counter()
    group.simulate(group.default_states(), torques, DT, steps * DT)
    return group.size * steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sizes', type=int, nargs='+', default=[1, 10, 100, 300, 1000])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--robot-steps', type=int, default=200_000,
                        help='robot-steps per measurement (steps = this / N, at least 200)')
    args = parser.parse_args()
    print(f'batch benchmark on {os.cpu_count()} cores: diff_drive, RK4 dt = 1 ms, median of '
          f'{args.repeats} (the machine may be shared: figures are noisy)')
    print('| N robots | robot-steps/s, friction on | friction off | friction on, creeping |')
    print('|---|---|---|---|')
    for size in args.sizes:
        steps = max(200, args.robot_steps // size)
        rates = [statistics.median(robot_steps_per_second(fleet(size, friction), steps, torque)
                                   for _ in range(args.repeats))
                 for friction, torque in ((True, DRIVING), (False, DRIVING), (True, CREEPING))]
        print(f'| {size} | ' + ' | '.join(f'{rate / 1e6:.2f} M' for rate in rates) + ' |')


if __name__ == '__main__':
    main()
