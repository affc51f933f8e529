"""A recorded run is complete or says it is not: ``rig --bag`` checks the bag against
every sample the plant says it sent (its diagnostics ``samples``, ``first_stamp``,
``last_stamp``) and exits 3 naming what is missing; in lock-step it makes the plant
wait for the recorder by default (``lockstep_acked``), so a frozen recorder costs
time, not samples."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from conftest import ROOT, leftover_nodes, ros_args_in_process, run_cli
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from rotor_bag.review import main as review_main
from rotor_bag.writer import BagWriter, QosDescription

# rig's exit code for a bag that lacks samples (rotor_compose.bringup.cli.EXIT_INCOMPLETE_BAG).
EXIT_INCOMPLETE_BAG = 3


def recording_gaps(*args, **kwargs) -> list[str]:
    from rotor_compose.bringup.recording_check import recording_gaps as gaps

    return gaps(*args, **kwargs)

BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
TS_NS = 2_000_000


def _enc(k: int, t0: int = 0) -> bytes:
    m = JointState(name=["pitch", "yaw"], position=[0.0, 0.0])
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t0 + k * TS_NS, 1_000_000_000)
    return serialize_message(m)


def _bag(path: Path, kept, t0: int = 0, account: dict[str, str] | None = None) -> Path:
    """A bag of the samples ``kept``; with ``account``, then the plant's diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    w = BagWriter(path)
    for topic in ("/trms/encoders", "/trms/tachometers"):
        w.add_topic(topic, "sensor_msgs/msg/JointState", [QosDescription()])
    if account is not None:
        w.add_topic("/trms/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
                    [QosDescription()])
    for k in kept:
        for topic in ("/trms/encoders", "/trms/tachometers"):
            w.write(topic, _enc(k, t0), k, k)
    if account is not None:
        status = DiagnosticStatus(name="trms_node: plant", values=[
            KeyValue(key=key, value=value) for key, value in account.items()])
        w.write("/trms/diagnostics", serialize_message(DiagnosticArray(status=[status])),
                10**9, 10**9)
    w.close()
    return path


def _plant(n: int, t0: int = 0, sent: int | None = None) -> dict[str, str]:
    """The plant's last word on a run of ``n`` sample instants (``sent`` of them sent)."""
    return {"samples": str(n if sent is None else sent), "first_stamp": str(t0),
            "last_stamp": str(t0 + (n - 1) * TS_NS), "finished": "true"}


def test_a_complete_bag_has_no_gaps(tmp_path) -> None:
    from rotor_compose.bringup import cli as rig

    assert rig.EXIT_INCOMPLETE_BAG == EXIT_INCOMPLETE_BAG
    assert recording_gaps(_bag(tmp_path / "b", range(500)), _plant(500), "/trms",
                          "lockstep") == []


def test_lockstep_gaps_are_named_at_the_head_inside_and_at_the_tail(tmp_path) -> None:
    """The issue's bags: one lacked the last 690 samples (ended at 38.618 s instead of
    39.998 s), one a 5.2 s stretch; a hand-started recorder the first 68."""
    kept = [k for k in range(68, 1000 - 100) if not 300 <= k < 310]
    gaps = recording_gaps(_bag(tmp_path / "b", kept), _plant(1000), "/trms", "lockstep")
    assert len(gaps) == 2                                   # encoders and tachometers
    assert gaps[0].startswith("/trms/encoders holds 822 of the 1000 samples the plant sent")
    assert "0.000-0.134 s (68)" in gaps[0]
    assert "0.600-0.618 s (10)" in gaps[0]
    assert "1.800-1.998 s (100)" in gaps[0]


def test_realtime_gaps_are_counted_against_what_the_plant_sent(tmp_path) -> None:
    """Real time: the plant skips samples it could not take in time (not the recorder's
    loss), so the bag is held to the plant's count of samples sent."""
    t0 = 1_700_000_000_000_000_000
    skipped = set(range(0, 1000, 50))                      # the plant's missed_samples
    sent = [k for k in range(1000) if k not in skipped]
    assert recording_gaps(_bag(tmp_path / "a", sent, t0), _plant(1000, t0, len(sent)),
                          "/trms", "realtime") == []
    lost = [k for k in sent if k > 30]
    gaps = recording_gaps(_bag(tmp_path / "b", lost, t0), _plant(1000, t0, len(sent)),
                          "/trms", "realtime")
    assert gaps[0].startswith(f"/trms/encoders holds {len(lost)} of the {len(sent)}")
    assert "none in the first 0.062 s" in gaps[0]


def test_without_the_plants_account_the_bag_is_not_called_complete(tmp_path) -> None:
    gaps = recording_gaps(_bag(tmp_path / "b", range(10)), {}, "/trms", "lockstep")
    assert gaps
    assert "could not be checked" in gaps[0]


def test_a_stale_account_is_not_taken_for_the_plants_last_word(tmp_path) -> None:
    """A diagnostics message from mid-run (1244 samples of a run that sent 10000 went
    missing as the last one rig saw) would have the full bag called short of samples."""
    bag = _bag(tmp_path / "b", range(1000))
    stale = dict(_plant(1000, sent=244), finished="false")
    gaps = recording_gaps(bag, stale, "/trms", "lockstep")
    assert len(gaps) == 1
    assert "final account" in gaps[0]
    assert "could not be checked" in gaps[0]
    # A plant that failed says so in its last word: that account is final.
    failed = dict(_plant(1000), finished="false", error="sample loop failed")
    assert recording_gaps(bag, failed, "/trms", "lockstep") == []


def test_the_plants_last_word_in_the_bag_stands_in_for_one_the_monitor_missed(tmp_path):
    """rig's monitor, starved on a loaded machine, missed the plant's final diagnostics
    (``make demo`` beside a loaded suite); the recorder had them: the bag is checked
    against them, and a bag short of samples is still called so."""
    stale = dict(_plant(1000, sent=244), finished="false")
    assert recording_gaps(_bag(tmp_path / "a", range(1000), account=_plant(1000)), stale,
                          "/trms", "lockstep") == []
    gaps = recording_gaps(_bag(tmp_path / "b", range(900), account=_plant(1000)), stale,
                          "/trms", "lockstep")
    assert gaps[0].startswith("/trms/encoders holds 900 of the 1000 samples the plant sent")
    # Neither the monitor nor the bag has the last word: not checked, and said so.
    mid_run = dict(_plant(1000, sent=500), finished="false")
    gaps = recording_gaps(_bag(tmp_path / "c", range(1000), account=mid_run), stale,
                          "/trms", "lockstep")
    assert "final account" in gaps[0]


def _frozen_run(ros_env, ros_node, tmp_path: Path, freeze: float, *rig_args: str
                ) -> subprocess.CompletedProcess[str]:
    """``rig trms --mode lockstep --duration 8 --bag`` (4000 samples) with its recorder
    frozen (SIGSTOP) after the 500th sample until the plant published 3000 more (three
    times what its writers keep for a reader) or ``freeze`` s passed."""
    from rosgraph_msgs.msg import Clock

    ticks: list[Clock] = []
    ros_node.create_subscription(Clock, "/clock", ticks.append, BEST_EFFORT)
    rig = subprocess.Popen([sys.executable, "-m", "rotor_compose.bringup.cli", "trms", "--mode",
                            "lockstep", "--duration", "8", "--bag", str(tmp_path / "bag"),
                            *rig_args], env=ros_env, cwd=ROOT, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True)
    try:
        assert ros_node.spin_until(lambda: len(ticks) > 500 or rig.poll() is not None, 120)
        pids = [pid for pid, cmd in leftover_nodes(ros_env["ROS_DOMAIN_ID"], with_pid=True)
                if "rotor_bag.recorder_node" in cmd]
        assert len(pids) == 1
        os.kill(pids[0], signal.SIGSTOP)
        frozen_at = len(ticks)
        ros_node.spin_until(lambda: len(ticks) - frozen_at > 3000, freeze)
        state = Path(f"/proc/{pids[0]}/stat").read_text().rsplit(")", 1)[1].split()[0]
        os.kill(pids[0], signal.SIGCONT)
        assert state == "T"                                  # it was frozen all along
        assert ros_node.spin_until(lambda: rig.poll() is not None, 170)
    finally:
        if rig.poll() is None:
            rig.kill()
        _, err = rig.communicate(timeout=30)
    return subprocess.CompletedProcess(rig.args, rig.returncode, "", err)


def test_rig_bag_in_lockstep_waits_for_a_frozen_recorder_by_default(ros_env, ros_node,
                                                                    tmp_path) -> None:
    """SIGSTOP of the recorder mid-run for up to 8 s. Lock-step outruns the plant's writer
    history (contract.PUBLISHER_DEPTH samples) within seconds, and the bag lost the rest:
    before, the wait was the plant file's opt-in, and by default a frozen recorder lost
    thousands of samples while rig said "recorded the run", exit 0. Now the plant waits for
    its readers' acknowledgements before it is four fifths of its history ahead; after
    SIGCONT the run goes on and the bag holds every sample of every topic, as rig says."""
    res = _frozen_run(ros_env, ros_node, tmp_path, 8.0)
    assert res.returncode == 0, res.stderr
    assert "every sample the plant sent" in res.stderr
    review = run_cli(review_main, str(tmp_path / "bag"), "--json")
    assert review.returncode == 0, review.stderr
    topics = json.loads(review.stdout)["topics"]
    for topic in ("/trms/encoders", "/trms/tachometers", "/trms/motor_voltage",
                  "/trms/tsmc_state", "/clock"):
        assert topics[topic]["count"] == 4000, topic
    for topic in ("/trms/encoders", "/trms/tachometers", "/trms/tsmc_state", "/clock"):
        assert topics[topic]["lost_samples"] == 0, topic


def test_rig_bag_without_the_wait_names_what_the_bag_lacks_and_exits_3(ros_env, ros_node,
                                                                       tmp_path) -> None:
    # Frozen until the plant is surely past its writers' history (a loaded machine runs
    # lock-step slower).
    res = _frozen_run(ros_env, ros_node, tmp_path, 60.0, "--no-ack")
    assert res.returncode == EXIT_INCOMPLETE_BAG, res.stderr
    assert "the recording is INCOMPLETE: /trms/encoders holds" in res.stderr
    assert "missing: " in res.stderr


def test_no_periodic_status_goes_out_after_the_plants_last_word(ros_env, ros_node,
                                                                monkeypatch) -> None:
    """The plant's final diagnostics are its account of the run, what a bag is checked
    against. A periodic status made just before them (by the supervisor's thread) came
    out just after them, saying "running" and one sample fewer: readers took it as the
    newest, and rig could not check the bag. Reproduced by holding that status between
    being made and being published while the final one goes out."""
    import threading

    from diagnostic_msgs.msg import DiagnosticArray

    from rotor_plant.trms.node import make_node
    from rotor_ros.qos import contract_qos

    got: list[DiagnosticArray] = []
    ros_node.create_subscription(DiagnosticArray, "/trms/diagnostics", got.append,
                                 contract_qos())
    with ros_args_in_process(ros_env, monkeypatch, "trms_node", "--params-file",
                             str(ROOT / "config" / "trms.yaml"),
                             "-p", "diagnostics_rate:=0.1"):    # the test's statuses only
        node = make_node()
        try:
            assert ros_node.spin_until(lambda: node.pub_diag.get_subscription_count() > 0, 30)
            made, final_sent = threading.Event(), threading.Event()
            make = node.diagnostic_values

            def held_values() -> dict[str, str]:
                values = make()
                if threading.current_thread().name == "periodic":
                    made.set()
                    final_sent.wait(2.0)       # the final status overtakes this one, if it can
                return values

            node.diagnostic_values = held_values
            periodic = threading.Thread(target=node.publish_diagnostics, name="periodic")
            periodic.start()
            assert made.wait(10)
            node.core.finished = True         # the run is over (stop_after reached)
            node.publish_diagnostics(final=True)
            final_sent.set()
            periodic.join(10)
            node.publish_diagnostics()        # a later periodic status: not published
            node.publish_diagnostics(final=True)     # a second final word, as a sentinel

            def finished(msg: DiagnosticArray) -> bool:
                return {kv.key: kv.value for kv in msg.status[0].values}["finished"] == "true"

            # One writer's messages arrive in order: once the sentinel is here, so is every
            # status published before it.
            assert ros_node.spin_until(lambda: sum(map(finished, got)) >= 2, 10)
            first = next(k for k, m in enumerate(got) if finished(m))
            assert all(finished(m) for m in got[first:]), [m.status[0].message for m in got]
        finally:
            node.stop_publishing()
            node.destroy_node()
