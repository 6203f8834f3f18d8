# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
``python -m mr_dynamics.tools.urdf ROBOT.yaml [--prefix robot1/] [--base-link NAME]``.

Print the URDF of the robot file's model and joint names (:mod:`mr_dynamics.urdf`), each link
name prefixed with ``--prefix``, its root link named ``--base-link`` (default base_link, as the
simulator's ``base_frame_id``). A bad robot file or root link name: one line naming the file or
option and the value, exit 2.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from mr_dynamics.config import ConfigError, load_robot
from mr_dynamics.urdf import BASE_LINK, robot_urdf


def parser() -> argparse.ArgumentParser:
    """Build the command-line parser."""
    cli = argparse.ArgumentParser(prog='urdf', description="Print the URDF of a robot file's "
                                  'model (masses, inertias, wheels and steering).')
    cli.add_argument('robot', help='robot file (config/robots/*.yaml layout)')
    cli.add_argument('--prefix', default='', help='prefix of every link name, e.g. robot1/ '
                     '(as tf_frame_prefix)')
    cli.add_argument('--base-link', default=BASE_LINK, metavar='NAME',
                     help=f'name of the root link (as base_frame_id; default {BASE_LINK})')
    return cli


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status."""
    args = parser().parse_args(argv)
    try:
        model, joints = load_robot(args.robot)
    except ConfigError as err:
        print(f'urdf: {err}', file=sys.stderr)
        return 2
    try:
        text = robot_urdf(model, joints, args.prefix, args.base_link)
    except ValueError as err:
        print(f'urdf: {err}', file=sys.stderr)
        return 2
    sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
