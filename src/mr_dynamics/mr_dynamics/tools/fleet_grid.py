# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
``python -m mr_dynamics.tools.fleet_grid N --robot ROBOT.yaml [-o FLEET.yaml]``: a fleet file.

N robots ``robot1..N`` of one robot file on a square grid (``--spacing`` m apart), for
``simulator --ros-args -p fleet_file:=FLEET.yaml``. Written to ``-o`` or printed.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Sequence

from mr_dynamics import fleet
import yaml


def parser() -> argparse.ArgumentParser:
    """Build the command-line parser."""
    cli = argparse.ArgumentParser(prog='fleet_grid', description='Write a fleet file of N '
                                  'robots of one robot file on a square grid.')
    cli.add_argument('count', type=int, help='number of robots')
    cli.add_argument('--robot', required=True, help='robot file (absolute in the output)')
    cli.add_argument('--spacing', type=float, default=1.0, help='grid spacing [m] (1.0)')
    cli.add_argument('--prefix', default='robot', help='robot name prefix (robot)')
    cli.add_argument('-o', '--output', help='fleet file to write (default: print it)')
    return cli


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status."""
    args = parser().parse_args(argv)
    try:
        document = fleet.grid(args.count, os.path.abspath(args.robot), args.spacing,
                              args.prefix)
    except ValueError as err:
        print(f'fleet_grid: {err}', file=sys.stderr)
        return 2
    text = yaml.safe_dump(document, sort_keys=False, default_flow_style=None)
    if args.output:
        with open(args.output, 'w', encoding='utf-8') as stream:
            stream.write(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
