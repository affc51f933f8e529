"""``mcap_recorder``: record every topic of the graph to a rosbag2 bag (MCAP storage).

    ros2 run rotor_plant mcap_recorder --ros-args -p path:=runs/run \
        [-p overwrite:=true] [-p topics:=/trms/encoders,/trms/motor_voltage] \
        [-p regex:='^/trms/'] [-p exclude:='^/rosout$']

Takes every topic (or the selected ones), including topics that appear after
it started, with a reader QoS adapted to the publishers' offers (best-effort
publishers included), and writes the CDR bytes as received, stamped with the
message info's receive time (log time; kept from going back on a topic, see
:mod:`rotor_bag.delivery`) and source time (publish time). It
also stores the parameters of every node of the graph and the project's
version as metadata records. ``path`` is a bag folder, as ``ros2 bag record
-s mcap -o path`` writes it (``path/path_0.mcap``, and ``metadata.yaml`` once
closed), or one file when it ends in ``.mcap``. SIGINT/SIGTERM close the bag
with its summary; after a hard kill, every chunk written before is still
readable (``bag_review``; ``bag_repair`` writes a complete, indexed copy). An
existing bag is never overwritten unless asked. Exit codes: 0 closed cleanly, 2
refused to start (parameters, an existing bag, a file that cannot be written), 4
a write failed while recording (disk full, file size limit): one line names the
file and the error, the file keeps what reached the disk.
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

from rotor_bag.delivery import DeliveryClock
from rotor_bag.layout import BagLayoutError
from rotor_bag.metadata import (
    METADATA_PARAMETERS,
    METADATA_PROVENANCE,
    METADATA_RUN,
    parse_run_info,
    project_version,
)
from rotor_bag.msgdefs import DefinitionError
from rotor_bag.tap_node import TapParams, TopicTap, describe_qos
from rotor_bag.writer import EXIT_WRITE_FAILED, BagExistsError, BagWriter
from rotor_base.errors import ConfigError
from rotor_base.paramspec import spec
from rotor_ros.params import declare_and_load
from rotor_ros.provenance import ParameterCollector
from rotor_ros.qos import contract_qos
from rotor_ros.runner import init_or_report

# Shutdown: keep taking messages until none came for _QUIET s (at most _DRAIN_MAX s).
# The readers may hold a backlog of up to their depth (20000) per topic that the plant
# already counts as delivered (acknowledged: lock-step waits for that, not for the disk).
# At 5 s a recorder that had been starved of CPU or frozen left part of it behind (a
# frozen-recorder run at load 10 lost 427 of 10000 encoder samples with every one
# acknowledged); rig stops the recorder last, when nothing new comes, so the quiet rule
# ends the drain and the cap only bounds a publisher that never stops.
_QUIET = 0.3
_DRAIN_MAX = 60.0
# A pause after each wake-up while recording, so that a wake-up finds several messages to
# take (TopicTap drains its reader): the standard executor's cost is per wake-up. 2 ms is
# a few samples of each topic at 500 Hz, far inside the readers' depth and lock-step's
# acknowledgement window (800 samples).
_BATCH_PAUSE = 0.002


@dataclass(frozen=True)
class RecorderParams:
    """Output file and writer settings."""

    path: str = spec("", "output bag (required): a folder in rosbag2's layout, or one "
                     "file if the name ends in .mcap")
    overwrite: bool = spec(False, "replace an existing bag at 'path' (never a folder holding "
                           "other files)")
    chunk_size: int = spec(262144, "bytes of messages per compressed chunk (at most what a "
                           "hard kill loses, with flush_period)", low=1024, high=2**30)
    flush_period: float = spec(0.5, "push written chunks to the OS this often [s]",
                               positive=True, high=60.0)
    parameters: bool = spec(True, "store the parameters of every node of the graph")
    run_info: str = spec("", "what the run is, as a JSON mapping (rig, scenario, seed, "
                         "event_time...), stored as the metadata record 'rotor_rig_run' "
                         "(rig --bag sets it; bag_review measures from its event_time)")


class RecorderNode(Node):
    """Thin node: a :class:`TopicTap` feeding a :class:`BagWriter`."""

    def __init__(self) -> None:
        super().__init__("mcap_recorder", automatically_declare_parameters_from_overrides=True)
        self.params, tap = declare_and_load(self, [(RecorderParams, ""), (TapParams, "")])
        if not self.params.path:
            raise ConfigError("parameter 'path' is empty: expected the output bag (a folder, "
                              "or a file ending in .mcap)")
        try:
            self.bag: BagWriter | None = BagWriter(Path(self.params.path),
                                                   self.params.overwrite,
                                                   self.params.chunk_size)
        except (BagExistsError, BagLayoutError) as err:
            raise ConfigError(str(err)) from err
        except OSError as err:
            raise ConfigError(f"bag '{self.params.path}': cannot be written "
                              f"({err.strerror})") from err
        self.failure = ""
        try:
            self.bag.add_metadata(METADATA_PROVENANCE, project_version())
            if self.params.run_info:
                self.bag.add_metadata(METADATA_RUN, parse_run_info(self.params.run_info))
            self.bag.flush()
        except OSError as err:
            # A full disk at start: say so now, not "recording to" and a 0-byte file.
            self.bag.abandon()
            raise ConfigError(f"bag '{self.params.path}': cannot be written "
                              f"({err.strerror})") from err
        self.received = 0
        self.delivery = DeliveryClock()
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
        recv = int(info.get("received_timestamp") or time.time_ns())
        try:
            self.bag.write(topic, data, log_time=self.delivery.log_time(topic, recv),
                           publish_time=int(info.get("source_timestamp") or recv))
        except OSError as err:
            self._write_failed(err)
            return
        self.received += 1

    def _store_parameters(self, fqn: str, text: str) -> None:
        if self.bag is not None:
            try:
                self.bag.add_metadata(METADATA_PARAMETERS, {"node": fqn, "parameters": text})
            except OSError as err:
                self._write_failed(err)

    def _flush(self) -> None:
        if self.bag is not None:
            try:
                self.bag.flush()
            except OSError as err:
                self._write_failed(err)

    def _write_failed(self, err: OSError) -> None:
        """The disk refused a write: one line, stop recording, keep what is on disk.

        The summary cannot be written either; what reached the disk reads as an
        incomplete bag (``bag_review``: exit 3; ``bag_repair`` makes it whole).
        """
        bag, self.bag = self.bag, None
        if bag is None:
            return
        self.failure = (f"cannot write bag '{bag.path}': {err.strerror or err} "
                        f"(errno {err.errno}); stopped after {self.received} messages, "
                        "the file keeps what reached the disk")
        self.get_logger().fatal(self.failure)
        try:
            bag.close()
        except OSError:
            bag.abandon()

    def _publish_diagnostics(self) -> None:
        counts = {t: v.count for t, v in (self.bag.topics.items() if self.bag else ())}
        values = [KeyValue(key="messages", value=str(self.received)),
                  KeyValue(key="topics", value=str(len(counts))),
                  KeyValue(key="receive_times_held", value=str(self.delivery.held))]
        values += [KeyValue(key=t, value=str(c)) for t, c in sorted(counts.items())]
        msg = DiagnosticArray(status=[DiagnosticStatus(
            level=DiagnosticStatus.OK, name=f"{self.get_name()}: recorder",
            message=f"recording to {self.params.path}", hardware_id="mcap", values=values)])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(msg)

    def close(self) -> None:
        """Finish the bag (summary, statistics, rosbag2 metadata)."""
        bag = getattr(self, "bag", None)    # None too when __init__ failed
        collector = getattr(self, "collector", None)
        if bag is not None and collector is not None and collector.unanswered():
            self.get_logger().warning("parameters not stored (no answer before the bag "
                                      f"closed): {', '.join(collector.unanswered())}")
        if bag is not None:
            self.bag = None
            bag.close()
            self.get_logger().info(f"closed {bag.path}: {self.received} messages")

    def destroy_node(self) -> None:
        """Close the bag before the node goes (on SIGINT/SIGTERM too)."""
        try:
            self.close()
        except OSError as err:
            self._write_failed(err)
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
        while rclpy.ok() and not stop["signal"] and not node.failure:
            executor.spin_once(timeout_sec=0.1)
            time.sleep(_BATCH_PAUSE)
        deadline = time.monotonic() + (0.0 if node.failure else _DRAIN_MAX)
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
            try:
                node.close()
            except OSError as err:
                node._write_failed(err)  # noqa: SLF001 (the disk filled while closing)
            code = EXIT_WRITE_FAILED if node.failure else code
            node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


if __name__ == "__main__":
    main()
