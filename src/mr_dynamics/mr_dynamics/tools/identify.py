# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
``identify BAG... --robot BASE.yaml -o ROBOT.yaml``: fit a robot file to recorded tests.

Options: ``[--fit NAME,...] [--namespace NS] [--ground-truth] [--validate BAG ...]
[--plots DIR] [--window S] [--no-refine] [--no-effort] [--inputs wheels|commands]``.

Each BAG is a rosbag2 bag or a directory of bags (as ``sysid_run`` writes them); every bag is
one record (:func:`mr_dynamics.sysid.record_from_bag`): the wheel inputs and the
``joint_states`` wheel speeds, which are fitted; with ``--ground-truth`` the ``ground_truth``
twist is fitted instead (and drawn as the measured path), else ``odom`` only gives the path.
BASE gives the kind, the actuator and every parameter not fitted: a ``diff_drive`` is fitted
by :func:`mr_dynamics.identification.fit` (default: every parameter its actuator allows; DC
motors from the bags' wheel efforts and motor currents when every bag has them, unless
``--no-effort``: the report's ``route`` line says which); a
``first_order`` by :func:`mr_dynamics.identification.fit_first_order`, its time constants and
gains, with BASE's wheel radius and separation mapping the wheel speeds to (v, ω); its inputs
are by default the recorded wheel inputs (left, right) mapped to ((u_r + u_l)/2,
(u_r - u_l)/2), as from a diff drive's bags, or with ``--inputs commands`` the recorded
commands themselves (a ``first_order`` robot's bags).

Prints the report (stdout), writes ROBOT.yaml (every parameter of BASE with the fitted ones,
the joints, and a comment block naming the bags, the date and the fit) and, with ``--plots``,
the figures of :mod:`mr_dynamics.identification_plots`. Bad input (a missing bag, an unknown
parameter, a kind that cannot be fitted, an existing ROBOT.yaml) is one line on stderr and
exit status 2.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
from pathlib import Path
import sys
from typing import Any, Callable, Sequence

from mr_dynamics import bags, config, identification, identification_plots, sysid
from mr_dynamics.identification import Fit, Record, RecordScore
from mr_dynamics.models import Model
import numpy as np

#: Kinds identify fits.
KINDS = ('diff_drive', 'first_order')
ODOMETRY = 'nav_msgs/msg/Odometry'


class InputError(ValueError):
    """Bad input: printed as one line, exit status 2."""


def parser() -> argparse.ArgumentParser:
    """Build the command-line parser."""
    cli = argparse.ArgumentParser(
        prog='identify', description='Fit a robot file (diff_drive or first_order) to '
        'recorded tests by least squares; report the estimates and the fit statistics.')
    cli.add_argument('bags', nargs='+', metavar='BAG',
                     help='a rosbag2 bag, or a directory of bags (as sysid_run writes)')
    cli.add_argument('--robot', required=True, metavar='BASE.yaml',
                     help='robot file giving the kind, actuator and unfitted parameters')
    cli.add_argument('-o', '--output', required=True, metavar='ROBOT.yaml',
                     help='robot file to write (never overwritten)')
    cli.add_argument('--fit', metavar='NAME,...',
                     help='parameters to fit (default: all the kind and actuator allow)')
    cli.add_argument('--namespace', default='', metavar='NS', help='robot namespace')
    cli.add_argument('--ground-truth', action='store_true',
                     help='fit the ground_truth twist instead of the joint_states speeds')
    cli.add_argument('--validate', nargs='+', action='extend', default=[], metavar='BAG',
                     help='held-out bags (or directories of bags) to predict')
    cli.add_argument('--plots', metavar='DIR', help='directory for PNG figures')
    cli.add_argument('--window', type=float, default=0.25, metavar='S',
                     help='integral-form window [s] (default 0.25)')
    cli.add_argument('--no-refine', action='store_true',
                     help='skip the refinement on the simulated wheel speeds')
    cli.add_argument('--no-effort', action='store_true',
                     help='DC motors: ignore the recorded wheel efforts and motor currents '
                     '(fit from the voltages and speeds alone)')
    cli.add_argument('--speeds-from', choices=('positions', 'velocities'), default='positions',
                     help='wheel speeds: central differences of the joint_states positions '
                     '(default) or their reported velocities')
    cli.add_argument('--inputs', choices=identification.FIRST_ORDER_INPUTS,
                     help='first_order only: the recorded inputs are wheel inputs (default) '
                     "or the model's commands")
    return cli


# --- input ------------------------------------------------------------------------------------
def bag_paths(arguments: Sequence[str]) -> list[Path]:
    """Every bag named: a bag directory itself, or the bags inside a directory, sorted."""
    paths: list[Path] = []
    for argument in arguments:
        path = Path(argument)
        if (path / 'metadata.yaml').is_file():
            paths.append(path)
            continue
        inside = sorted(p for p in path.iterdir() if (p / 'metadata.yaml').is_file()) \
            if path.is_dir() else []
        if not inside:
            what = 'no such file or directory' if not path.exists() else \
                'neither a rosbag2 bag (metadata.yaml) nor a directory of bags'
            raise InputError(f'bag {argument}: {what}')
        paths += inside
    return paths


def fit_names(text: str | None, model: Model[Any]) -> list[str]:
    """Parameters to fit: ``--fit`` (comma-separated) or every one the kind allows."""
    valid = (identification.FIRST_ORDER_PARAMETERS if model.kind == 'first_order'
             else identification.DIFF_DRIVE_PARAMETERS[model.actuator_kind])
    if text is None:
        return list(valid)
    names = [n.strip() for n in text.split(',') if n.strip()]
    unknown = [n for n in names if n not in valid]
    if unknown or not names:
        raise InputError(f'--fit {text}: {", ".join(unknown) or "no parameter"} cannot be '
                         f'fitted for {model.kind} ({model.actuator_kind}); valid: '
                         f'{", ".join(valid)}')
    return names


def load_base(path: str, inputs: str | None) -> tuple[Model[Any], tuple[str, ...]]:
    """Load the base model and joints; InputError for a kind identify does not fit."""
    model, joints = config.load_robot(path)
    if model.kind not in KINDS:
        raise InputError(f'--robot {path}: kind {model.kind} cannot be identified; identify '
                         f'fits {", ".join(KINDS)}')
    if inputs is not None and model.kind != 'first_order':
        raise InputError(f'--inputs {inputs}: only for first_order, not {model.kind}')
    return model, joints


def unique_names(paths: Sequence[Path]) -> list[str]:
    """Record names: each bag's directory name, with its parent's where names repeat."""
    names = [p.name for p in paths]
    return [f'{p.parent.name}/{p.name}' if names.count(p.name) > 1 else p.name for p in paths]


def read_records(paths: Sequence[Path], model: Model[Any], joints: Sequence[str],
                 args: argparse.Namespace) -> list[Record]:
    """One record per bag; InputError naming a bag that lacks what the fit needs."""
    records = []
    for path, name in zip(paths, unique_names(paths)):
        try:
            record = sysid.record_from_bag(path, model, joints, args.namespace,
                                           twist_topic(args), name, args.speeds_from)
        except ValueError as err:
            raise InputError(str(err)) from None
        if args.ground_truth and record.twist is None:
            raise InputError(f'{path}: no {args.namespace.rstrip("/")}/{twist_topic(args)} '
                             f'({ODOMETRY}) to fit')
        records.append(record)
    return records


def read_path(path: Path, topic: str) -> identification_plots.Path2D | None:
    """Poses of the Odometry messages on ``topic`` (header stamps), or None without any."""
    rows = []
    for _, _, msg in bags.read_messages(path, [topic]):
        pose, stamp = msg.pose.pose, msg.header.stamp
        q = pose.orientation
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        rows.append((stamp.sec + 1e-9 * stamp.nanosec, pose.position.x, pose.position.y, yaw))
    if not rows:
        return None
    t, x, y, yaw = np.array(rows).T
    return identification_plots.Path2D(t, x, y, np.unwrap(yaw))


# --- fit --------------------------------------------------------------------------------------
def run_fit(model: Model[Any], records: Sequence[Record], names: Sequence[str],
            args: argparse.Namespace, measurement: str) -> Fit:
    """Fit ``names`` of ``model`` to ``records`` as the options say; InputError if it fails."""
    try:
        if model.kind == 'first_order':
            return identification.fit_first_order(
                model, records, names, inputs=args.inputs or 'wheels', window=args.window,
                refine=not args.no_refine, measurement=measurement)
        return identification.fit(model, records, names, window=args.window,
                                  refine=not args.no_refine, measurement=measurement,
                                  use_drive=not args.no_effort)
    except ValueError as err:
        raise InputError(f'the fit failed: {err}') from None


def clipped_inputs(model: Model[Any], inputs: str, records: Sequence[Record]) -> list[str]:
    """Warnings for a first_order whose command limits clip the recorded inputs."""
    if model.kind != 'first_order':
        return []
    high = model.input_limits()[1]
    warnings = []
    for record in records:
        peak = np.max(np.abs(identification_plots.model_inputs(model, inputs, record.u)),
                      axis=0)
        for name, largest, limit in zip(model.input_names, peak, high):
            if largest > limit:
                warnings.append(f'record {record.name!r}: |{name}| reaches {largest:.3g}, '
                                f"above the base's limit {limit:.3g}: clipped (raise the "
                                'limit in BASE if the inputs are volts)')
    return warnings


# --- report -------------------------------------------------------------------------------------
def estimate_lines(result: Fit) -> list[str]:
    """One line per fitted parameter: value, standard error, 95 % interval, unit, or why not."""
    lines = [f'{"parameter":28} {"value":>12} {"std. error":>11}  '
             f'{"95 % interval":27} unit']
    for name, e in result.estimates.items():
        if e.value is None or e.standard_error is None or e.interval is None:
            lines.append(f'{name:28} not identifiable: {e.reason}')
            continue
        interval = f'[{e.interval[0]:.6g}, {e.interval[1]:.6g}]'
        lines.append(f'{name:28} {e.value:12.6g} {e.standard_error:11.3g}  {interval:27} '
                     f'{e.unit}')
    return lines


def score_lines(scores: Sequence[RecordScore]) -> list[str]:
    """Simulated-velocity r² and RMSE per record."""
    width = max([len(s.name) for s in scores] + [6])
    return [f'  {"record":{width}} {"sim. r²":>9} {"RMSE [rad/s]":>13}'] + [
        f'  {s.name:{width}} {s.r_squared:9.4f} {s.rmse:13.4g}' for s in scores]


def report_lines(result: Fit, validation: Sequence[RecordScore], warnings: Sequence[str],
                 measurement: str) -> list[str]:
    """Return the whole report, as SysId shows it."""
    base = result.base
    how = 'refined on the simulated wheel speeds' if result.refined else 'linear solution'
    lines = [f'{base.kind} ({base.actuator_kind}), {len(result.scores)} records, measured '
             f'{measurement}, {how}',
             f'route: {result.route_summary or identification.ROUTES[result.route]}',
             *estimate_lines(result),
             f'condition number: {result.condition_number:.4g}',
             f'integral-domain r²: {result.integral_r_squared:.5f}',
             'fit records (simulated wheel speeds):', *score_lines(result.scores)]
    if validation:
        lines += ['held-out records (simulated wheel speeds):', *score_lines(validation)]
    all_warnings = [*result.warnings, *warnings]
    lines += ['warnings:', *[f'  {w}' for w in all_warnings]] if all_warnings else \
        ['warnings: none']
    return lines


def comment_lines(result: Fit, args: argparse.Namespace, paths: Sequence[Path],
                  validation: Sequence[RecordScore], measurement: str) -> list[str]:
    """Return the robot file's comment block: bags, date, fitted values, statistics."""
    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')
    lines = [f'Identified by identify on {now} from {len(paths)} bag(s), base {args.robot}, '
             f'measured {measurement}, window {args.window:g} s'
             f'{", refined" if result.refined else ""}:',
             *[f'  {os.fspath(p)}' for p in paths],
             f'Route: {result.route_summary or identification.ROUTES[result.route]}']
    if result.base.kind == 'first_order' and result.inputs == 'wheels':
        lines.append('Commands are the wheel inputs (left, right) as ((u_r + u_l)/2, '
                     '(u_r - u_l)/2) in their unit.')
    lines.append('Fitted (value ± standard error):')
    for name, e in result.estimates.items():
        lines.append(f'  {name} = {e.value:.6g} ± {e.standard_error:.3g} {e.unit}'
                     if e.value is not None and e.standard_error is not None else
                     f'  {name}: not identifiable, base value kept ({e.reason})')
    lines.append(f'Condition number {result.condition_number:.4g}, integral-domain r² '
                 f'{result.integral_r_squared:.5f}; simulated-velocity r² / RMSE [rad/s]:')
    lines += [f'  {s.name}: {s.r_squared:.4f} / {s.rmse:.4g}' for s in result.scores]
    if validation:
        lines.append('Held out, simulated-velocity r² / RMSE [rad/s]:')
        lines += [f'  {s.name}: {s.r_squared:.4f} / {s.rmse:.4g}' for s in validation]
    return lines


# --- output -------------------------------------------------------------------------------------
def write_robot(path: str, text: str) -> None:
    """Write the robot file; InputError if it exists (never overwritten) or cannot be made."""
    try:
        with open(path, 'x', encoding='utf-8') as stream:
            stream.write(text)
    except FileExistsError:
        raise InputError(f'-o {path}: exists already (robot files are never overwritten)'
                         ) from None
    except OSError as err:
        raise InputError(f'-o {path}: cannot write: {err.strerror}') from None


def write_plots(out_dir: Path, result: Fit, records: Sequence[Record],
                held_out: Sequence[tuple[Path, Record, RecordScore]], joints: Sequence[str],
                args: argparse.Namespace, measurement: str) -> list[Path]:
    """Write every figure of the fit and of each held-out record (its path: with odometry)."""
    written = identification_plots.fit_figures(result, records, joints, out_dir, args.window,
                                               measurement)
    topic = f'{args.namespace.rstrip("/")}/{twist_topic(args)}'
    for path, record, score in held_out:
        written += identification_plots.validation_figures(
            result, record, score, joints, out_dir, read_path(path, topic), topic, measurement)
    return written


def twist_topic(args: argparse.Namespace) -> str:
    """Return the topic suffix of the measured twist and path."""
    return 'ground_truth' if args.ground_truth else 'odom'


def identify(args: argparse.Namespace, out: Callable[[str], None]) -> None:
    """Run the whole command; InputError, ValueError for bad input."""
    if os.path.lexists(args.output):
        raise InputError(f'-o {args.output}: exists already (robot files are never '
                         'overwritten)')
    if not (math.isfinite(args.window) and args.window > 0.0):
        raise InputError(f'--window {args.window!r}: must be a finite number > 0 [s]')
    model, joints = load_base(args.robot, args.inputs)
    names = fit_names(args.fit, model)
    paths, held_out_paths = bag_paths(args.bags), bag_paths(args.validate)
    measurement = 'twist' if args.ground_truth else 'wheel_speeds'
    records, held_out = (read_records(p, model, joints, args) for p in (paths, held_out_paths))
    result = run_fit(model, records, names, args, measurement)
    validation = result.validate(held_out, measurement) if held_out else ()
    warnings = clipped_inputs(model, args.inputs or 'wheels', [*records, *held_out])
    for line in report_lines(result, validation, warnings, measurement):
        out(line)
    text = config.robot_file_text(result.model(), joints, comment_lines(
        result, args, paths, validation, measurement))
    write_robot(args.output, text)
    out(f'wrote {args.output}')
    if args.plots:
        for path in write_plots(Path(args.plots), result, records,
                                list(zip(held_out_paths, held_out, validation)), joints,
                                args, measurement):
            out(f'wrote {path}')


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status."""
    args = parser().parse_args(argv)
    try:
        identify(args, print)
    except (ValueError, OSError) as err:  # InputError, ConfigError, BagError among them
        print(f'identify: {err}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
