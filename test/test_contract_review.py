"""``bag_review`` of a TRMS run of any controller: no ``tsmc_state``, the commands paired
from ``motor_voltage`` with the samples they answered, the offsets from the run info."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli
from mcap.writer import CompressionType, Writer
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_bag.metadata import METADATA_RUN
from rotor_bag.msgdefs import full_definition
from rotor_bag.reader import read_bag
from rotor_bag.review import main as review_main
from rotor_bag.series import trms_closed_loop

T0 = 1_000_000_000
TS = 2_000_000


def write_user_run(path: Path, commands: dict[int, list[float]], n: int = 200,
                   run: dict[str, str] | None = None,
                   params: dict[str, str] | None = None) -> Path:
    """Encoders (pitch 0.01 rad read) at 500 Hz and, for sample k in ``commands``, one
    ``motor_voltage`` logged 0.5 ms after it, as a recorder receives an answer; ``run``
    the run info (``{}``: none, a run recorded by hand), ``params`` a node's stored
    parameters."""
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=4096, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="test")
        js = w.register_schema("sensor_msgs/msg/JointState", "ros2msg",
                               full_definition("sensor_msgs/msg/JointState").encode())
        fa = w.register_schema("std_msgs/msg/Float64MultiArray", "ros2msg",
                               full_definition("std_msgs/msg/Float64MultiArray").encode())
        enc = w.register_channel("/trms/encoders", "cdr", js)
        cmd = w.register_channel("/trms/motor_voltage", "cdr", fa)
        if run != {}:
            w.add_metadata(METADATA_RUN, run if run is not None else {
                "rig": "trms", "scenario": "start_offset", "event_time": "0.0",
                "pitch_offset": "-0.5", "yaw_offset": "0.25"})
        if params is not None:
            w.add_metadata("ros_parameters", params)
        for k in range(n):
            t = T0 + TS * k
            m = JointState(name=["pitch", "yaw"], position=[0.01, 0.0])
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1_000_000_000)
            w.add_message(enc, log_time=t, publish_time=t, data=serialize_message(m))
            if k in commands:
                w.add_message(cmd, log_time=t + 500_000, publish_time=t + 500_000,
                              data=serialize_message(Float64MultiArray(data=commands[k])))
        w.finish()
    return path


def test_commands_are_paired_held_and_the_offsets_come_from_the_run_info(tmp_path) -> None:
    # Answers to samples 0 and 5 only; 5's is beyond the limits; 7's is of the wrong length.
    path = write_user_run(tmp_path / "run.mcap",
                          {0: [1.0, 0.5], 5: [3.0, -0.2], 7: [9.0]}, n=10)
    from rotor_bag.figures import run_info

    bag = read_bag(path)
    loop = trms_closed_loop(bag, {}, run_info(bag))
    assert not isinstance(loop, str), loop
    assert loop.source == "motor_voltage"
    np.testing.assert_allclose(loop.errors[:, 0], 0.01 - 0.5)
    np.testing.assert_allclose(loop.errors[:, 1], 0.25)
    want = [[1.0, 0.5]] * 5 + [[2.5, -0.2]] * 5          # held; clipped to the contract
    np.testing.assert_array_equal(loop.volts, want)
    np.testing.assert_array_equal(loop.saturated, [False] * 5 + [True] * 5)


def test_a_hand_started_run_takes_the_offsets_its_controller_was_given(tmp_path) -> None:
    """A bag of a user's controller on a real rig, recorded by hand: no run info, so the
    encoder offsets come from the controller's stored parameters (was: "no tsmc_state,
    and no encoder offsets in the run info", no figures)."""
    answers = {k: [1.0, 0.5] for k in range(200)}
    told = {"node": "/trms/law_node",
            "parameters": "law: my_law:MyLaw\npitch_offset: -0.5\nyaw_offset: 0.25\n"}
    out = run_cli(review_main, str(write_user_run(tmp_path / "hand.mcap", answers, run={},
                                                  params=told)), "--json")
    assert out.returncode == 0, out.stderr
    fig = json.loads(out.stdout)["rigs"]["trms"]
    assert fig["commands_from"] == "motor_voltage"
    # The readings plus the offsets the controller was given, held all run.
    np.testing.assert_allclose([fig["final_error"]["pitch"], fig["final_error"]["yaw"]],
                               [0.49, 0.25], atol=1e-12)
    np.testing.assert_allclose(fig["control_effort_rms"], [1.0, 0.5], atol=1e-3)
    # Without a controller that was told them, the review says where it looked.
    other = {"node": "/trms/other", "parameters": "gain: 1.0\n"}
    out = run_cli(review_main, str(write_user_run(tmp_path / "none.mcap", answers, run={},
                                                  params=other)))
    assert "or in a controller's stored parameters (pitch_offset, yaw_offset)" in out.stdout


def test_review_prints_the_figures_of_a_bag_without_controller_state(tmp_path) -> None:
    path = write_user_run(tmp_path / "run.mcap", {k: [1.2, 0.6] for k in range(200)})
    out = run_cli(review_main, str(path), "--json")
    assert out.returncode == 0, out.stderr
    fig = json.loads(out.stdout)["rigs"]["trms"]
    assert fig["commands_from"] == "motor_voltage"
    assert fig["samples"] == 200
    assert fig["control_effort_rms"] == pytest.approx([1.2, 0.6])
    assert fig["rms_error"]["pitch"] == pytest.approx(0.49)


@pytest.mark.parametrize(("run", "why"), [
    ({"rig": "trms", "pitch_offset": "high", "yaw_offset": "0"}, "'pitch_offset'"),
    ({"rig": "trms"}, "no encoder offsets in the run info"),
])
def test_a_run_info_without_usable_offsets_is_named(run, why, tmp_path) -> None:
    path = write_user_run(tmp_path / "run.mcap", {0: [1.0, 0.5]}, run=run)
    out = run_cli(review_main, str(path))
    assert why in out.stdout + out.stderr
    assert "Traceback" not in out.stderr
