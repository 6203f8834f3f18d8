#!/usr/bin/env python3
# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Identification benchmark: prints its figures, asserts nothing about speed.

A real-robot-sized case: --minutes of 100 Hz data (SysId's ramps and steps, forward and
backward, straight and turning, repeated; 4096-tick encoders, speeds from central differences)
of a diff_drive unlike the defaults, fitted by ``identification.fit`` (mass, inertia, viscous
and Coulomb friction). Prints the time of the fit (median over --repeats), with and without the
simulated-velocity refinement, and the estimates' errors.

    scripts/bench.sh benchmarks/bench_identification.py --minutes 10 --repeats 3
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from mr_dynamics import identification, models, sysid
from mr_dynamics.simulation import Simulation

TRUTH = {'mass': 7.3, 'inertia': 0.21, 'viscous_friction': 0.011, 'coulomb_friction': 0.04}
DT, EVERY, TICKS = 0.0025, 4, 4096  # physics step [s], steps per 100 Hz sample, encoder ticks


def record(model, test: sysid.Experiment, name: str) -> identification.Record:
    """One test (its duration, then 1 s at rest) sampled at 100 Hz as encoders see it."""
    sim = Simulation(model, model.wheel_joint_names, DT, command_timeout=10.0)
    angles, inputs, times = [], [], []
    steps = int(round((test.duration + 1.0) / DT))
    for k in range(steps + 1):
        t = k * DT
        if k % EVERY == 0:
            sim.hold(test.command(t) if t < test.duration else np.zeros(2))
            angles.append(model.wheel_positions(sim.x))
            inputs.append(sim.command.copy())
            times.append(t)
        sim.step()
    tick = 2 * math.pi / TICKS
    counted = np.floor(np.array(angles) / tick) * tick
    t = np.array(times)
    return identification.Record(t, np.array(inputs), np.gradient(counted, t, axis=0),
                                 name=name)


def dataset(model, minutes: float) -> list[identification.Record]:
    tests = sysid.standard_tests(model, ramp=0.1, step=0.3, duration=3.0)
    records: list[identification.Record] = []
    while sum(r.t[-1] for r in records) < 60.0 * minutes:
        test = tests[len(records) % len(tests)]
        records.append(record(model, test, f'{test.name}-{len(records)}'))
    return records


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--repeats', type=int, default=3)
    options = parser.parse_args()
    truth = models.create('diff_drive', **TRUTH)
    base = models.create('diff_drive')
    start = time.perf_counter()
    records = dataset(truth, options.minutes)
    samples = sum(r.t.size for r in records)
    print(f'{samples} samples ({options.minutes:g} min at 100 Hz, {len(records)} tests) made '
          f'in {time.perf_counter() - start:.1f} s')
    for refine in (False, True):
        times, fit = [], None
        for _ in range(options.repeats):
            t0 = time.perf_counter()
            fit = identification.fit(base, records, fit=tuple(TRUTH), refine=refine)
            times.append(time.perf_counter() - t0)
        errors = ', '.join(f'{n} {fit.estimates[n].value / v - 1:+.2%}' for n, v in TRUTH.items())
        print(f'fit {"with" if refine else "without"} refinement: median '
              f'{statistics.median(times):.2f} s of {options.repeats}; errors: {errors}')


if __name__ == '__main__':
    main()
