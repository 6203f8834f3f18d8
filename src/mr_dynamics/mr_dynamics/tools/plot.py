# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
``plot BAG -o DIR [--namespace NS]``: PNG figures of a recorded run (see :mod:`mr_dynamics.plots`).

Prints the path of each figure written (stdout) and one line per figure skipped for want of
data (stderr). A bag that cannot be read, or an ambiguous or unknown namespace, is one line on
stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from mr_dynamics import bags, plots


def parser() -> argparse.ArgumentParser:
    """Build the command-line parser."""
    cli = argparse.ArgumentParser(
        prog='plot', description='Draw PNG figures of a run from a rosbag2 bag: x-y path, '
        'commanded vs achieved velocity, wheels, motors, slip, energy.')
    cli.add_argument('bag', help='bag directory (mcap or sqlite3)')
    cli.add_argument('-o', '--output', required=True, metavar='DIR',
                     help='directory for the PNG files (created if missing)')
    cli.add_argument('--namespace', metavar='NS',
                     help='robot namespace to plot (needed when the bag holds several)')
    return cli


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status."""
    args = parser().parse_args(argv)
    try:
        run = plots.load_run(args.bag, args.namespace)
        written, skipped = plots.render(run, args.output)
    except (bags.BagError, plots.PlotError) as err:
        print(f'plot: {err}', file=sys.stderr)
        return 2
    for line in skipped:
        print(line, file=sys.stderr)
    for path in written:
        print(path)
    return 0


if __name__ == '__main__':
    sys.exit(main())
