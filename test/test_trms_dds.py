"""trms_node and tsmc_node as real processes over Fast DDS (own domain per test)."""

from __future__ import annotations

import math
import signal

import numpy as np
import pytest
from conftest import CONFIG, assert_lockstep_equals_sim, skipped_on_the_grid
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_base.paramspec import load_ros_params
from rotor_base.scenarios import load_scenarios
from rotor_compose.analysis.trms import load_trms_params, trms_analysis
from rotor_compose.simulation.trms_loop import run_closed_loop, setup_run, summarize

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def _lockstep_responder(ros_node, command):
    """Answer every encoder sample with ``command(msg)``: a minimal controller."""
    pub = ros_node.create_publisher(Float64MultiArray, "/trms/motor_voltage", QOS)
    seen: list[JointState] = []
    tach: list[JointState] = []

    def on_enc(msg: JointState) -> None:
        seen.append(msg)
        pub.publish(Float64MultiArray(data=list(command(msg))))

    ros_node.create_subscription(JointState, "/trms/encoders", on_enc, QOS)
    ros_node.create_subscription(JointState, "/trms/tachometers", tach.append, QOS)
    return seen, tach


def test_motors_off_beam_settles_at_gravity_rest_angle(procs, ros_node) -> None:
    seen, _ = _lockstep_responder(ros_node, lambda m: (0.0, 0.0))
    procs.node("rotor_plant.trms.node", "-p", "mode:=lockstep", "-p",
               "encoders.zero_at_startup:=false", "-p", "initial.at_rest:=false",
               "-p", "initial.pitch:=0.0", "-p", "model.f_rv:=0.3",
               params_file=CONFIG / "trms.yaml")
    assert ros_node.spin_until(lambda: len(seen) >= 5000, 60), len(seen)
    rest = trms_analysis(load_trms_params(CONFIG / "trms.yaml"))["rest_pitch"]
    pitch = [m.position[0] for m in seen[-50:]]
    assert list(seen[0].name) == ["pitch", "yaw"]
    assert max(abs(p - rest) for p in pitch) <= 2 * 2 * math.pi / 4096


def test_hover_voltages_hold_the_beam_near_hover(procs, ros_node) -> None:
    hover = trms_analysis(load_trms_params(CONFIG / "trms.yaml"))["hover"]
    volts = (hover["voltage_main"], hover["voltage_tail"])
    seen, tach = _lockstep_responder(ros_node, lambda m: volts)
    procs.node("rotor_plant.trms.node", "-p", "mode:=lockstep", "-p",
               "initial.at_rest:=false", "-p", "initial.rotors_at_hover:=true",
               params_file=CONFIG / "trms.yaml")
    assert ros_node.spin_until(lambda: len(seen) >= 1500, 60)
    angles = np.array([m.position for m in seen[:1500]])
    assert np.max(np.abs(angles)) < 0.02
    speeds = np.array([m.velocity for m in tach[:1000]])
    np.testing.assert_allclose(speeds.mean(axis=0), [hover["omega_m"], hover["omega_r"]],
                               rtol=0.01)


def _diag_values(msg: DiagnosticArray) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.status[0].values}


@pytest.mark.realtime
def test_bad_commands_are_rejected_and_counted_realtime(procs, ros_node) -> None:
    diags: list[DiagnosticArray] = []
    samples: list[JointState] = []
    ros_node.create_subscription(DiagnosticArray, "/trms/diagnostics", diags.append, QOS)
    # As deep as the plant's history (2 s): a gap seen here is the plant's, not this
    # reader's.
    ros_node.create_subscription(JointState, "/trms/encoders", samples.append,
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    pub = ros_node.create_publisher(Float64MultiArray, "/trms/motor_voltage", QOS)
    proc = procs.node("rotor_plant.trms.node", params_file=CONFIG / "trms.yaml")
    assert ros_node.spin_until(lambda: len(samples) > 10 and pub.get_subscription_count() > 0, 20)
    n0 = len(samples)
    assert ros_node.spin_until(lambda: len(samples) >= n0 + 500, 10)
    n_diags = len(diags)
    # On the 2 ms grid always; a sample the plant could not take in time on a loaded
    # machine is skipped and counted, never published late or twice.
    skipped = skipped_on_the_grid([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                                   for m in samples[n0:n0 + 500]])
    assert ros_node.spin_until(lambda: len(diags) > n_diags + 1, 10)
    assert int(_diag_values(diags[-1])["missed_samples"]) >= skipped
    for data in ([math.nan, 0.0], [0.0, math.inf], [1.0], [1.0, 2.0, 3.0], [9.0, 0.0]):
        pub.publish(Float64MultiArray(data=data))

    def counted() -> bool:
        if not diags:
            return False
        v = _diag_values(diags[-1])
        return (v["rejected_nonfinite"] == "2" and v["rejected_length"] == "2"
                and v["clamped"] == "1")
    assert ros_node.spin_until(counted, 10), _diag_values(diags[-1]) if diags else None
    # The clamped command was valid: the watchdog trips 0.1 s later and reports it.
    assert ros_node.spin_until(lambda: _diag_values(diags[-1])["watchdog_trips"] == "1", 5)
    assert _diag_values(diags[-1])["voltage_main"] == "0.000000"
    assert procs.stop(proc, signal.SIGTERM) == 0


def test_bad_parameter_refuses_to_start_with_one_line(procs) -> None:
    proc = procs.node("rotor_plant.trms.node", "-p", "model.m_mr:=-1.0",
                      params_file=CONFIG / "trms.yaml")
    assert proc.wait(20) == 2
    with open(proc.log_path, encoding="utf-8") as f:  # type: ignore[attr-defined]
        lines = [ln for ln in f.read().splitlines() if ln.strip()]
    assert len(lines) == 1


@pytest.mark.parametrize("scenario", ["pitch_disturbance", "yaw_disturbance", "start_offset"])
def test_offline_closed_loop_returns_to_hover(scenario: str) -> None:
    sc = load_scenarios(CONFIG / "trms_scenarios.yaml")[scenario]
    setup = setup_run(load_ros_params(CONFIG / "trms.yaml", "trms_node"),
                      load_ros_params(CONFIG / "tsmc.yaml", "tsmc_node"), sc, seed=3)
    s = summarize(setup, run_closed_loop(setup))
    assert s["settling_time"] is not None
    assert s["settling_time"] < 5.0
    assert max(s["final_error"].values()) < 0.01
    assert max(s["peak_error"].values()) >= (0.3 if scenario == "start_offset" else 0.2)


@pytest.mark.smoke
@pytest.mark.slow
def test_rig_lockstep_over_dds_equals_rotor_sim(ros_env, tmp_path) -> None:
    args = ["trms", "--scenario", "pitch_disturbance", "--duration", "4", "--seed", "5"]
    assert_lockstep_equals_sim(ros_env, tmp_path, args, (2000, 10))
