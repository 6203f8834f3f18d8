# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""QoS profiles between rclpy and a bag's ``offered_qos_profiles`` (``rosbags`` Qos)."""

from __future__ import annotations

from typing import Sequence

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

INFINITE = QosTime(9223372036, 854775807)  # rmw's "infinite" duration, as rosbag2 writes it
RECORD_DEPTH = 1000  # the recorder's queue per topic: a burst is kept, not dropped

_RELIABILITY = {ReliabilityPolicy.RELIABLE: QosReliability.RELIABLE,
                ReliabilityPolicy.BEST_EFFORT: QosReliability.BEST_EFFORT}
_DURABILITY = {DurabilityPolicy.TRANSIENT_LOCAL: QosDurability.TRANSIENT_LOCAL,
               DurabilityPolicy.VOLATILE: QosDurability.VOLATILE}
_HISTORY = {HistoryPolicy.KEEP_LAST: QosHistory.KEEP_LAST,
            HistoryPolicy.KEEP_ALL: QosHistory.KEEP_ALL}
_LIVELINESS = {LivelinessPolicy.AUTOMATIC: QosLiveliness.AUTOMATIC,
               LivelinessPolicy.MANUAL_BY_TOPIC: QosLiveliness.MANUAL_BY_TOPIC}


def _qos_time(duration: Duration) -> QosTime:
    ns = duration.nanoseconds
    if ns <= 0 or ns >= INFINITE.sec * 10**9:  # rmw's "unspecified" or "infinite"
        return INFINITE
    return QosTime(ns // 10**9, ns % 10**9)


def _duration(value: QosTime) -> Duration:
    if (value.sec, value.nsec) == (INFINITE.sec, INFINITE.nsec):
        return Duration()
    return Duration(seconds=value.sec, nanoseconds=value.nsec)


def to_bag(profile: QoSProfile) -> Qos:
    """Convert a publisher's offered QoS to a bag's ``offered_qos_profiles`` entry."""
    return Qos(_HISTORY.get(profile.history, QosHistory.KEEP_LAST), int(profile.depth),
               _RELIABILITY.get(profile.reliability, QosReliability.RELIABLE),
               _DURABILITY.get(profile.durability, QosDurability.VOLATILE),
               _qos_time(profile.deadline), _qos_time(profile.lifespan),
               _LIVELINESS.get(profile.liveliness, QosLiveliness.AUTOMATIC),
               _qos_time(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def from_bag(profile: Qos) -> QoSProfile:
    """Return the rclpy profile that re-offers a recorded one (a latched topic re-latches)."""
    reliability = {v: k for k, v in _RELIABILITY.items()}
    durability = {v: k for k, v in _DURABILITY.items()}
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(1, int(profile.depth)),
        reliability=reliability.get(profile.reliability, ReliabilityPolicy.RELIABLE),
        durability=durability.get(profile.durability, DurabilityPolicy.VOLATILE),
        deadline=_duration(profile.deadline), lifespan=_duration(profile.lifespan))


def subscription_qos(offered: Sequence[QoSProfile]) -> QoSProfile:
    """
    Return the recorder's subscription QoS for a topic's publishers, as rosbag2 adapts it.

    Reliable unless a publisher is best effort; transient local when every publisher is
    (so that latched messages sent before the recorder started are received).
    """
    best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                    for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
