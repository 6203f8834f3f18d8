# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Plot the paper's one-wheel case (lean 20°, spin 15 rad/s) without and with rolling resistance.

    .venv/bin/python examples/one_wheel_paths.py [out.png]

Without dissipation the robot circles right for ever; on concrete (C_rr = 0.015) it spirals in
and falls. Prints each case's fall time.
"""
import math
import sys

import matplotlib
import numpy as np

from mr_dynamics import integrators, models

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the file backend)


def run(rolling_resistance, seconds=12.0, dt=1e-3):
    """Times [s] and states of the paper's case until it falls or ``seconds`` pass."""
    robot = models.create('one_wheel', rolling_resistance=rolling_resistance)
    x = robot.default_state()
    x[robot.state_names.index('lean')] = math.radians(20.0)
    x[robot.state_names.index('spin_rate')] = 15.0
    states = [x]
    while len(states) * dt < seconds and not robot.fault(states[-1]):
        states.append(robot.wrap(integrators.step(robot, states[-1], np.zeros(2), dt)))
    return np.arange(len(states)) * dt, np.array(states), robot


def main(out='one_wheel_paths.png'):
    figure, (path, lean) = plt.subplots(1, 2, figsize=(11, 4.5))
    for rolling, label in ((0.0, 'no dissipation'), (0.015, 'concrete, C_rr = 0.015')):
        t, states, robot = run(rolling)
        fault = robot.fault(states[-1])
        print(f'{label}: ' + (f'falls at {t[-1]:.2f} s' if fault else f'upright after {t[-1]:.0f} s'))
        path.plot(states[:, 0], states[:, 1], label=label)
        lean.plot(t, np.degrees(states[:, robot.state_names.index('lean')]), label=label)
    path.set(xlabel='x [m]', ylabel='y [m]', title='contact-point path', aspect='equal')
    lean.set(xlabel='t [s]', ylabel='lean [°] (> 0: right)', title='lean')
    path.legend()
    figure.tight_layout()
    figure.savefig(out, dpi=100)
    print(f'wrote {out}')


if __name__ == '__main__':
    main(*sys.argv[1:])
