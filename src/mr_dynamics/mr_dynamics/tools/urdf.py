# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
``python -m mr_dynamics.tools.urdf ROBOT.yaml [--prefix robot1/]``: print the robot's URDF.

The URDF of the robot file's model and joint names (:mod:`mr_dynamics.urdf`), each link name
prefixed with ``--prefix``. A bad robot file: one line naming the file and field, exit 2.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from mr_dynamics.config import ConfigError, load_robot
from mr_dynamics.urdf import robot_urdf


def parser() -> argparse.ArgumentParser:
    """Build the command-line parser."""
    cli = argparse.ArgumentParser(prog='urdf', description="Print the URDF of a robot file's "
                                  'model (masses, inertias, wheels and steering).')
    cli.add_argument('robot', help='robot file (config/robots/*.yaml layout)')
    cli.add_argument('--prefix', default='', help='prefix of every link name, e.g. robot1/ '
                     '(as tf_frame_prefix)')
    return cli


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status."""
    args = parser().parse_args(argv)
    try:
        model, joints = load_robot(args.robot)
    except ConfigError as err:
        print(f'urdf: {err}', file=sys.stderr)
        return 2
    sys.stdout.write(robot_urdf(model, joints, args.prefix))
    return 0


if __name__ == '__main__':
    sys.exit(main())
