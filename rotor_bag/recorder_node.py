"""``mcap_recorder``: record every topic of the graph to a rosbag2-compatible MCAP file.

    ros2 run rotor_plant mcap_recorder --ros-args -p path:=runs/run.mcap \
        [-p overwrite:=true] [-p topics:=/trms/encoders,/trms/motor_voltage] \
        [-p regex:='^/trms/'] [-p exclude:='^/rosout$']

Takes every topic (or the selected ones), including topics that appear after
it started, with a reader QoS adapted to the publishers' offers (best-effort
publishers included), and writes the CDR bytes as received, stamped with the
message info's receive time (log time) and source time (publish time). It
also stores the parameters of every node of the graph and the project's
version as metadata records. SIGINT/SIGTERM close the file with its summary;
after a hard kill, every chunk written before is still readable
(``bag_review``). An existing file is never overwritten unless asked.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions

from rotor_bag.msgdefs import DefinitionError
from rotor_bag.provenance import (
    METADATA_PARAMETERS,
    METADATA_PROVENANCE,
    ParameterCollector,
    project_version,
)
from rotor_bag.tap import TapParams, TopicTap, describe_qos
from rotor_bag.writer import BagExistsError, BagWriter
from rotor_plant.errors import ConfigError
from rotor_plant.paramspec import spec
from rotor_plant.ros_common import contract_qos, init_or_report
from rotor_plant.ros_params import declare_and_load

# Shutdown: keep taking messages until none came for _QUIET s (at most _DRAIN_MAX s).
_QUIET = 0.3
_DRAIN_MAX = 5.0


@dataclass(frozen=True)
class RecorderParams:
    """Output file and writer settings."""

    path: str = spec("", "output .mcap file (required)")
    overwrite: bool = spec(False, "replace an existing file at 'path'")
    chunk_size: int = spec(262144, "bytes of messages per compressed chunk (at most what a "
                           "hard kill loses, with flush_period)", low=1024, high=2**30)
    flush_period: float = spec(0.5, "push written chunks to the OS this often [s]",
                               positive=True, high=60.0)
    parameters: bool = spec(True, "store the parameters of every node of the graph")


class RecorderNode(Node):
    """Thin node: a :class:`TopicTap` feeding a :class:`BagWriter`."""

    def __init__(self) -> None:
        super().__init__("mcap_recorder", automatically_declare_parameters_from_overrides=True)
        self.params, tap = declare_and_load(self, [(RecorderParams, ""), (TapParams, "")])
        if not self.params.path:
            raise ConfigError("parameter 'path' is empty: expected the output .mcap file")
        try:
            self.bag: BagWriter | None = BagWriter(Path(self.params.path),
                                                   self.params.overwrite,
                                                   self.params.chunk_size)
        except BagExistsError as err:
            raise ConfigError(str(err)) from err
        except OSError as err:
            raise ConfigError(f"bag '{self.params.path}': cannot be written "
                              f"({err.strerror})") from err
        self.bag.add_metadata(METADATA_PROVENANCE, project_version())
        self.received = 0
        self.tap = TopicTap(self, tap, self._on_message, self._on_new_topic)
        self.collector = (ParameterCollector(self, self._store_parameters)
                          if self.params.parameters else None)
        if self.collector is not None:
            self.create_timer(0.25, self.collector.poll)
        self.create_timer(self.params.flush_period, self._flush)
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", contract_qos())
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f"recording to {self.params.path}")

    def _on_new_topic(self, topic: str, ros_type: str, offers: list[QoSProfile],
                      type_hash: str) -> bool:
        if self.bag is None:
            return False
        try:
            self.bag.add_topic(topic, ros_type, [describe_qos(q) for q in offers], type_hash)
        except DefinitionError as err:
            self.get_logger().warning(f"not recording '{topic}': {err}")
            return False
        self.get_logger().info(f"recording {topic} [{ros_type}]")
        return True

    def _on_message(self, topic: str, ros_type: str, data: bytes,
                    info: dict[str, Any]) -> None:
        del ros_type
        if self.bag is None:
            return
        recv = info.get("received_timestamp") or time.time_ns()
        self.bag.write(topic, data, log_time=int(recv),
                       publish_time=int(info.get("source_timestamp") or recv))
        self.received += 1

    def _store_parameters(self, fqn: str, text: str) -> None:
        if self.bag is not None:
            self.bag.add_metadata(METADATA_PARAMETERS, {"node": fqn, "parameters": text})

    def _flush(self) -> None:
        if self.bag is not None:
            self.bag.flush()

    def _publish_diagnostics(self) -> None:
        counts = {t: v.count for t, v in (self.bag.topics.items() if self.bag else ())}
        values = [KeyValue(key="messages", value=str(self.received)),
                  KeyValue(key="topics", value=str(len(counts)))]
        values += [KeyValue(key=t, value=str(c)) for t, c in sorted(counts.items())]
        msg = DiagnosticArray(status=[DiagnosticStatus(
            level=DiagnosticStatus.OK, name=f"{self.get_name()}: recorder",
            message=f"recording to {self.params.path}", hardware_id="mcap", values=values)])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)

    def close(self) -> None:
        """Finish the bag (summary, statistics, rosbag2 metadata)."""
        bag = getattr(self, "bag", None)    # None too when __init__ failed
        if bag is not None:
            self.bag = None
            bag.close()
            self.get_logger().info(f"closed {bag.path}: {self.received} messages")

    def destroy_node(self) -> None:
        """Close the bag before the node goes (on SIGINT/SIGTERM too)."""
        self.close()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> None:
    """Entry point of ``mcap_recorder``.

    SIGINT and SIGTERM do not cut the recording short: the node first takes
    what its readers still hold (until nothing has come for ``_QUIET`` s, at
    most ``_DRAIN_MAX`` s), then closes the bag and exits with code 0.
    """
    stop = {"signal": 0}

    def on_signal(signum: int, frame: Any) -> None:
        del frame
        stop["signal"] = signum

    if not init_or_report(args, signal_handler_options=SignalHandlerOptions.NO):
        sys.exit(2)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    node: RecorderNode | None = None
    code = 0
    try:
        node = RecorderNode()
        executor = SingleThreadedExecutor()     # passes the message info to callbacks
        executor.add_node(node)
        while rclpy.ok() and not stop["signal"]:
            executor.spin_once(timeout_sec=0.1)
        deadline = time.monotonic() + _DRAIN_MAX
        last, quiet_since = node.received, time.monotonic()
        while time.monotonic() < deadline and time.monotonic() - quiet_since < _QUIET:
            executor.spin_once(timeout_sec=0.02)
            if node.received != last:
                last, quiet_since = node.received, time.monotonic()
    except ConfigError as err:
        rclpy.logging.get_logger("rotor_rig").fatal(f"refusing to start: {err}")
        code = 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


if __name__ == "__main__":
    main()
