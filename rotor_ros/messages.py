"""Building the contract's messages."""

from __future__ import annotations

from collections.abc import Sequence

from builtin_interfaces.msg import Time as TimeMsg
from sensor_msgs.msg import JointState


def joint_state(names: Sequence[str], stamp: TimeMsg, position: Sequence[float] = (),
                velocity: Sequence[float] = ()) -> JointState:
    """A JointState of the contract (no effort)."""
    msg = JointState(name=list(names), position=list(position), velocity=list(velocity))
    msg.header.stamp = stamp
    return msg


def pick(msg: JointState, names: Sequence[str], field: str = "position") -> list[float] | None:
    """``msg``'s ``field`` values (``position``, ``velocity``, ``effort``) of the joints
    ``names``, in that order; None when a joint is missing or the field is short."""
    values = getattr(msg, field)
    try:
        return [float(values[list(msg.name).index(n)]) for n in names]
    except (ValueError, IndexError):
        return None
