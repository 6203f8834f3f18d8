# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Print the README's kinds-and-parameters section (Markdown) from the parameter dataclasses.

    python -m mr_dynamics.tools.params_doc [kinds | simulator | bridge] > /tmp/section.md
"""

from __future__ import annotations

import sys
from typing import Any

from .. import models
from ..actuators import DCMotorParams, TorqueActuatorParams
from ..bridge import AXIS_PARAMETERS, BridgeParams
from ..control import AXES
from ..node_params import SimulatorParams
from ..params import describe
from ..teleop import TeleopParams


def _value(value: Any) -> str:
    if isinstance(value, str):
        return f'"{value}"' if not value or value.startswith('/') else value
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple):
        return ', '.join(_value(v) for v in value) or '[]'
    return f'{value:g}'


def _table(cls: Any) -> list[str]:
    lines = ['| parameter | default | unit | range | meaning |', '|---|---|---|---|---|']
    for row in describe(cls):
        if row['kind'] != 'nested':
            cells = (f'`{row["name"]}`', _value(row['default']), row['unit'],
                     row['range'].split(' [')[0], row['description'])
            lines.append('| ' + ' | '.join(cell.replace('|', '\\|') for cell in cells) + ' |')
    return lines


def _own_actuator_defaults(cls: Any) -> str:
    """Sentence listing the kind's nested defaults that differ from the actuator tables."""
    changed = []
    for row in describe(cls):
        if row['kind'] == 'nested':
            base = type(row['default'])()
            changed += [f'`{row["name"]}.{name}` = {_value(value)}'
                        for name, value in row['default'].to_dict().items()
                        if value != getattr(base, name)]
    return f' Actuator defaults of this kind: {", ".join(changed)}.' if changed else ''


def markdown() -> str:
    """Return the section's text."""
    lines = ['| kind | description | inputs |', '|---|---|---|']
    built = {kind: models.create(kind) for kind in models.KINDS}
    for kind, model in built.items():
        lines.append(f'| `{kind}` | {model.description} | `{", ".join(model.input_names)}` '
                     f'[{model.input_unit}] |')
    for kind, model in built.items():
        lines += ['', f'### `{kind}`: {model.description}', '',
                  f'States `{", ".join(model.state_names)}`; inputs '
                  f'`{", ".join(model.input_names)}` [{model.input_unit}]; wheel joints '
                  f'`{", ".join(model.wheel_joint_names)}`. Config: '
                  f'`config/robots/{kind}.yaml`.{_own_actuator_defaults(model.Params)}', '']
        lines += _table(model.Params)
    for title, cls in (('`torque.*` (actuator: torque)', TorqueActuatorParams),
                       ('`motor.*` (actuator: dc_motor)', DCMotorParams)):
        lines += ['', f'### Actuator parameters {title}', '',
                  'Every wheeled kind (all but `unicycle` and `first_order`) takes '
                  '`actuator: torque | dc_motor`.', '']
        lines += _table(cls)
    return '\n'.join(lines) + '\n'


def node_markdown(cls: Any) -> str:
    """Return the parameter table of a node schema (``SimulatorParams``, ``BridgeParams``)."""
    lines = _table(cls)
    if cls is BridgeParams:
        names = ', '.join(f'`{axis}`' for axis in AXES)
        lines += ['', f'Per twist axis ({names}), as `<axis>.<name>` (e.g. '
                  '`linear.x.max_velocity`); NaN (the default) leaves it unset:', '',
                  '| name | requirement | meaning |', '|---|---|---|']
        lines += [f'| `{name}` | {requirement} | {description} |'
                  for name, (description, requirement) in AXIS_PARAMETERS.items()]
    return '\n'.join(lines) + '\n'


def main() -> None:
    """Print the section named on the command line: kinds (default), simulator, bridge, teleop."""
    which = sys.argv[1] if len(sys.argv) > 1 else 'kinds'
    schemas: dict[str, Any] = {'simulator': SimulatorParams, 'bridge': BridgeParams,
                               'teleop': TeleopParams}
    if which != 'kinds' and which not in schemas:
        sys.exit(f'params_doc: section = {which!r}: must be one of kinds, '
                 f'{", ".join(schemas)}')
    print(markdown() if which == 'kinds' else node_markdown(schemas[which]), end='')


if __name__ == '__main__':
    main()
