"""Fault injection: each fault's effect on the plant core, and the same faults over DDS."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import assert_lockstep_equals_sim, run_module

from rotor_base.errors import ConfigError
from rotor_base.faults import FaultInjector, FaultParams
from rotor_plant.plant_core import core_for
from rotor_plant.trms.rig import InitialParams, TrmsReading, TrmsRig, TrmsRigParams


def _core(**faults):
    params = TrmsRigParams(initial=InitialParams(at_rest=False, rotors_at_hover=True),
                           faults=FaultParams(**faults))
    rig = TrmsRig(params, np.random.default_rng(0))
    return core_for(rig, 2, 500.0, 1000.0, 0.1, 0.0, params.faults, 0, TrmsReading), rig


def _run(core, rig, seconds: float, command=(1.0, 0.5)):
    """Lock-step with a fixed command; returns the (t, reading or None) of every sample."""
    out = []

    def on_sample(t: float) -> None:
        out.append((t, core.sense(rig.read())))

    core.take_sample(on_sample)
    while core.next_sample <= seconds:
        core.command(list(command))
        core.step_sample(on_sample)
    return out


def _at(samples, t):
    return next(r for s, r in samples if abs(s - t) < 1e-9)


def test_encoder_glitch_offsets_one_joint_inside_its_window_only() -> None:
    clean = _run(*_core(), 1.0)
    glitched = _run(*_core(encoder_glitch=(0.2, 0.4, 1, 0.05)), 1.0)
    assert _at(glitched, 0.3).yaw - _at(clean, 0.3).yaw == pytest.approx(0.05, abs=1e-12)
    assert _at(glitched, 0.3).pitch == _at(clean, 0.3).pitch
    assert _at(glitched, 0.5) == _at(clean, 0.5)          # the plant itself is unchanged


def test_encoder_dropout_sends_no_samples_and_counts_them() -> None:
    core, rig = _core(encoder_dropout=(0.1, 0.2))
    samples = _run(core, rig, 0.5)
    dropped = [t for t, r in samples if r is None]
    assert dropped[0] == pytest.approx(0.1)
    assert dropped[-1] == pytest.approx(0.198)
    assert core.faults.counts["samples_dropped"] == len(dropped) == 50


def test_stuck_tachometers_hold_the_value_of_the_window_start() -> None:
    samples = _run(*_core(tacho_stuck=(0.2, 0.6)), 1.0, command=(2.5, 2.5))
    inside = [r.main_speed for t, r in samples if 0.2 <= t < 0.6]
    assert len(set(inside)) == 1
    assert _at(samples, 0.7).main_speed != inside[0]      # released


def test_tacho_noise_adds_the_configured_spread() -> None:
    clean = _run(*_core(), 2.0)
    noisy = _run(*_core(tacho_noise=(0.0, 5.0, 5.0)), 2.0)
    extra = np.array([n.main_speed - c.main_speed for (_, n), (_, c) in zip(noisy, clean,
                                                                          strict=True)])
    assert np.std(extra) == pytest.approx(5.0, rel=0.1)


def test_sensor_delay_reports_the_reading_of_delay_seconds_before() -> None:
    clean = _run(*_core(), 1.0, command=(2.5, 0.0))
    delayed = _run(*_core(sensor_delay=(0.5, 1.0, 0.1)), 1.0, command=(2.5, 0.0))
    assert _at(delayed, 0.7).pitch == _at(clean, 0.6).pitch
    assert _at(delayed, 0.7).t == _at(clean, 0.6).t        # the value is old ...
    assert _at(delayed, 0.3) == _at(clean, 0.3)


def test_command_delay_applies_each_command_late() -> None:
    core, rig = _core(command_delay=(0.0, 10.0, 0.05))
    core.command([1.0, 0.2])
    assert rig.voltage == (0.0, 0.0)
    core.advance_to(0.048, lambda t: None)
    assert rig.voltage == (0.0, 0.0)
    core.advance_to(0.052, lambda t: None)
    assert rig.voltage == (1.0, 0.2)


def test_lost_commands_trip_the_watchdog_like_silence() -> None:
    core, rig = _core(command_loss=(0.0, 10.0, 1.0))
    _run(core, rig, 0.5)
    assert core.faults.counts["commands_lost"] == 250
    assert core.watchdog_active
    assert rig.voltage == (0.0, 0.0)


def test_motor_degradation_scales_the_applied_voltage() -> None:
    core, rig = _core(motor_gain=(0.0, 1.0, 0.5, 1.0))
    core.command([2.0, 1.0])
    assert rig.voltage == (1.0, 1.0)
    core.advance_to(1.5, lambda t: None)
    core.command([2.0, 1.0])
    assert rig.voltage == (2.0, 1.0)


@pytest.mark.parametrize(("field", "value", "match"), [
    ("encoder_dropout", (1.0,), "groups of 2"),
    ("command_loss", (0.0, 1.0, 1.5), "out of range"),
    ("sensor_delay", (2.0, 1.0, 0.1), r"window \[2, 1\]"),
    ("encoder_glitch", (0.0, 1.0, 0.5, 0.1), "out of range"),
])
def test_fault_windows_are_validated(field: str, value, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        FaultParams(**{field: value})


def test_faults_off_leave_the_run_bit_identical() -> None:
    inj = FaultInjector(FaultParams(), np.random.default_rng(0), ("pitch",), ())
    assert not inj.enabled
    a = _run(*_core(), 0.5)
    b = _run(*_core(tacho_noise=(10.0, 11.0, 1.0)), 0.5)  # a window that never comes
    assert a == b


@pytest.mark.slow
def test_faults_over_dds_equal_rotor_sim_and_are_marked_in_the_bag(ros_env, tmp_path) -> None:
    """The faults scenario: lock-step over DDS, recorded; the same trajectory offline."""
    args = ["trms", "--scenario", "faults", "--duration", "11", "--seed", "1"]
    # 0.1 s of samples dropped: 5500 - 50 rows.
    assert_lockstep_equals_sim(ros_env, tmp_path, args, (5500 - 50, 10),
                               ("--bag", str(tmp_path / "faults.mcap")))
    review = run_module("rotor_bag.review", str(tmp_path / "faults.mcap"), "--json")
    assert review.returncode == 0, review.stderr
    report = json.loads(review.stdout)
    # The dropout shows as lost samples on the stamp grid, apart from receive gaps.
    assert report["topics"]["/trms/encoders"]["lost_samples"] == 50
    fig = report["rigs"]["trms"]
    assert [w["fault"] for w in fig["faults"]] == ["tacho_stuck", "motor_gain", "command_loss",
                                                   "encoder_dropout", "encoder_glitch"]
    counters = fig["plant_counters"]
    assert counters["samples_dropped"] == "50"
    assert int(counters["commands_lost"]) > 100
    assert counters["lockstep_timeouts"] == "0"          # dropped samples did not stall


def test_yaw_cable_torque_pulls_back_to_the_start_yaw() -> None:
    from rotor_plant.trms.rig import DisturbanceParams

    params = TrmsRigParams(disturbance=DisturbanceParams(cable_stiffness=0.02))
    rig = TrmsRig(params, np.random.default_rng(0))
    x = rig.x.copy()
    x[1] += 0.5
    assert rig.external_torques(0.0, x) == pytest.approx((0.0, -0.01))


def test_helicopter_torque_pulse_adds_torque_over_inertia_in_its_window() -> None:
    from rotor_plant.heli3dof.rig import HeliDisturbance, HeliInitial, HeliRig, HeliRigParams

    params = HeliRigParams(initial=HeliInitial(at_rest=False),
                           disturbance=HeliDisturbance(travel=(1.0, 0.5, 0.082)))
    rig = HeliRig(params, np.random.default_rng(0))
    x = rig.x
    assert rig.derivative(1.2, x)[5] - rig.derivative(0.5, x)[5] == pytest.approx(0.1)
    assert rig.derivative(1.6, x) == rig.derivative(0.5, x)


@pytest.mark.parametrize(("late", "missed"), [(0.0, 0), (0.4, 0), (1.0, 1), (1.3, 1),
                                               (3.7, 3)])
def test_a_stall_takes_only_the_newest_sample_and_counts_the_skipped(late, missed) -> None:
    """Real time: a sample clock woken ``late`` sample periods after a sample was due
    takes that sample only if it is less than a period old, never a burst."""
    core, _ = _core()
    taken: list[float] = []
    for k in range(6):
        core.advance_to(k * 0.002, taken.append)           # on time: 0, 2, ... 10 ms
    assert core.counters.missed_samples == 0
    n0 = len(taken)
    core.advance_to(0.012 + late * 0.002, taken.append)    # the sample due at 12 ms, late
    np.testing.assert_allclose(taken[n0:], [0.012 + missed * 0.002], atol=1e-12)
    assert core.counters.missed_samples == missed
    assert core.counters.samples == n0 + 1
    assert core.next_sample == pytest.approx(0.012 + (missed + 1) * 0.002, abs=1e-12)
