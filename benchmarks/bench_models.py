#!/usr/bin/env python3
# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Model benchmark: one RK4 step of every kind, in-process; prints its figures.

    scripts/bench.sh benchmarks/bench_models.py [--steps 20000 --repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from mr_dynamics import config, integrators
from mr_dynamics.simulation import Simulation

ROBOTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config',
                      'robots')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=20000)
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args()
    print(f'model benchmark: dt = 1 ms RK4, median of {args.repeats} x {args.steps} steps')
    print('| robot file | states | µs per RK4 step (model alone) | µs per simulation step |')
    print('|---|---|---|---|')
    for name in sorted(f for f in os.listdir(ROBOTS) if f.endswith('.yaml')):
        model, joints = config.load_robot(os.path.join(ROBOTS, name))
        # A robot that must be balanced rolls unforced, self-stable at 2 m/s; the others drive.
        u = np.zeros(len(model.input_names)) if model.balancing else \
            np.full(len(model.input_names), 0.05)
        start_state = model.moving_state((2.0, 0.0, 0.0)) if model.balancing else \
            model.default_state()
        advance = integrators.list_stepper(model, 'rk4')
        alone, full = [], []
        for _ in range(args.repeats):
            x = start_state.tolist()
            ul = u.tolist()
            start = time.perf_counter()
            for _ in range(args.steps):
                x = advance(x, ul, 1e-3)
            alone.append((time.perf_counter() - start) / args.steps * 1e6)
            sim = Simulation(model, joints, 1e-3, command_timeout=1e9, odometry_every=10)
            sim.x = start_state
            sim.hold(u)
            start = time.perf_counter()
            for _ in range(args.steps):
                sim.step()
            full.append((time.perf_counter() - start) / args.steps * 1e6)
        print(f'| {name} | {len(model.state_names)} | {statistics.median(alone):.1f} | '
              f'{statistics.median(full):.1f} |')


if __name__ == '__main__':
    main()
