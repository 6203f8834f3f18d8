# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Messages for the bags that unit tests write: any type of a typestore, all zero."""

from __future__ import annotations

import numpy as np
from rosbags.typesys.store import Nodetype


def blank(store, msgtype):
    """Return a message of ``msgtype`` with every field zero or empty."""
    fields = store.fielddefs[msgtype][1]
    return store.types[msgtype](**{name: _zero(store, node) for name, node in fields})


def _zero(store, node):
    kind, detail = node
    if kind == Nodetype.NAME:
        return blank(store, detail)
    if kind == Nodetype.BASE:
        return '' if detail[0] == 'string' else 0.0 if detail[0].startswith('float') else 0
    element, length = detail
    if element[0] == Nodetype.BASE and element[1][0] != 'string':
        return np.zeros(length, dtype=element[1][0])
    return [_zero(store, element) for _ in range(length)]
