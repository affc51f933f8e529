"""ROS helpers shared by every node of the project: contract QoS, message
construction, and the standard ``main()`` loop."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
import rclpy.executors
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from rotor_plant import contract
from rotor_plant.errors import ConfigError


def contract_qos(depth: int = contract.QOS_DEPTH) -> QoSProfile:
    """QoS of every contract topic: reliable, keep-last ``depth``, volatile.

    Readers take the default depth; the nodes' publishers
    ``contract.PUBLISHER_DEPTH`` (see there).
    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def joint_state(names: Sequence[str], stamp: TimeMsg, position: Sequence[float] = (),
                velocity: Sequence[float] = ()) -> JointState:
    """A JointState of the contract (no effort)."""
    msg = JointState(name=list(names), position=list(position), velocity=list(velocity))
    msg.header.stamp = stamp
    return msg


def run_node(make: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Standard ``main()`` of our nodes: init, spin, clean exit.

    A :class:`ConfigError` at start-up is one clear line and exit code 2.
    """
    if not init_or_report(args):
        return 2
    node = None
    code = 0
    try:
        node = make()
        executor = _executor()
        executor.add_node(node)
        while rclpy.ok() and not getattr(node, "done", False):
            executor.spin_once(timeout_sec=0.1)
    except ConfigError as err:
        rclpy.logging.get_logger("rotor_rig").fatal(f"refusing to start: {err}")
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()
    return code


def init_or_report(args: Sequence[str] | None, **kwargs: Any) -> bool:
    """``rclpy.init``; a command line rcl rejects (a missing or malformed
    ``--params-file``) is one line on the log instead of a traceback."""
    try:
        rclpy.init(args=args, **kwargs)
    except _rclpy.RCLError as err:
        reason = str(err).split(", at ", 1)[0].removeprefix("failed to initialize rcl: ")
        rclpy.logging.get_logger("rotor_rig").fatal(f"refusing to start: {reason}")
        return False
    return True


def _executor() -> rclpy.executors.Executor:
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:  # older rclpy: fall back to the standard executor
        return rclpy.executors.SingleThreadedExecutor()
    return EventsExecutor()


# A controller that has had no sample for this long reports it (wall seconds).
STALE_AFTER = 0.5


def data_status(last_sample: float | None, last_status: str, now: float) -> tuple[int, str]:
    """Diagnostic level and message of a sample-driven controller.

    ``last_sample``: ``time.monotonic()`` of the last sample (None: none yet).
    Without samples the controller sends nothing, and the plant's watchdog
    turns the motors off; this makes the silence visible.
    """
    if last_sample is None:
        return DiagnosticStatus.WARN, "no_data: no sample received yet"
    if now - last_sample > STALE_AFTER:
        return DiagnosticStatus.WARN, f"no_data: no sample for {now - last_sample:.1f} s"
    level = DiagnosticStatus.OK if last_status == "ok" else DiagnosticStatus.WARN
    return level, last_status


def controller_diagnostics(node: Node, hardware_id: str, last_sample: float | None,
                           last_status: str, values: dict[str, str]) -> DiagnosticArray:
    """The ``DiagnosticArray`` a controller node publishes: one status named
    ``"<node>: controller"``, its level and message from :func:`data_status`,
    ``values`` as key-values, stamped with the node's clock now."""
    level, message = data_status(last_sample, last_status, time.monotonic())
    msg = DiagnosticArray(status=[DiagnosticStatus(
        level=level, name=f"{node.get_name()}: controller", message=message,
        hardware_id=hardware_id, values=[KeyValue(key=k, value=v) for k, v in values.items()])])
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg
