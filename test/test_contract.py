"""One conformance check, every plant back end: ``contract_check`` (docs/contract.md,
"Conformance") against both emulators, the sensor half of a bag replay, a short
driver on the kit (test/kit_driver.py), the UDP example driver with its firmware
(trms_udp_pair), and the kit driver broken on purpose, each
broken one failing for its named reason.
"""

from __future__ import annotations

import json
import shlex
import subprocess
import sys

import numpy as np
import pytest
from conftest import CONFIG, ROOT
from numpy.testing import assert_allclose

from rotor_driver.conformance import (
    FirstSamples,
    SensorMsg,
    check_delivery,
    check_rest_pose,
    check_samples,
    check_stamp_clock,
    check_stamps,
    rig_spec,
)

KIT_DRIVER = ROOT / "test" / "kit_driver.py"


TS_NS = 2_000_000


def _stamps(steps_in_ts: list[float], jitter_ns: int = 0) -> list[int]:
    """Stamps [ns] from steps in Ts, with a deterministic jitter of +- ``jitter_ns``."""
    t = 1_700_000_000 * 10**9 + np.cumsum([0.0, *steps_in_ts]) * TS_NS
    wobble = (np.arange(t.size) * 37_003) % (2 * jitter_ns + 1) - jitter_ns if jitter_ns else 0
    return [int(v) for v in t + wobble]


@pytest.mark.parametrize(("steps", "jitter_ns", "problem", "missed"), [
    ([1.0] * 500, 0, None, 0),                                    # the emulator's grid
    ([1.0] * 500, 100_000, None, 0),                              # acquisition jitter
    # A driver starved of CPU: 10 % of the steps skip 1-4 samples; the stamps are right.
    ([1.0] * 9 * 50 + [2.0, 3.0, 5.0, 2.0, 2.0] * 10, 100_000, None, 10 * (1 + 2 + 4 + 1 + 1)),
    # Starved harder, beside a loaded suite: two steps in three skip a sample, the median
    # step is 2 Ts (the rate check failed it: "median step 3.8370 ms"); the grid is Ts.
    ([1.0, 2.0, 2.0] * 333, 100_000, None, 666),
    ([1.0] * 6 + [0.0] + [1.0] * 493, 0, "1 steps not increasing", None),   # a repeated stamp
    ([1.0] * 480 + [0.3, 1.7] * 10, 0, "more than 0.4 Ts from their place", None),  # a burst
    # Wake-up jitter of the acquisition clock, up to 0.35 Ts: a late stamp next to an
    # early one makes a step of 0.3 Ts (was failed: "steps shorter than 0.5 Ts").
    (list(np.diff(np.arange(1000) + np.where(np.arange(1000) % 97 == 0, 0.35, 0.0)
                  - np.where(np.arange(1000) % 97 == 1, 0.35, 0.0))), 100_000, None, 0),
    # Stamps off any whole number of Ts: a receipt time, not the acquisition time.
    ([1.0] * 450 + [1.5] * 50, 0, "90.0 % of steps within 25 % of a whole number of Ts", None),
])
def test_the_stamp_rule_judges_the_stamps_not_the_punctuality(steps, jitter_ns, problem,
                                                             missed) -> None:
    rate, rule = check_stamps(rig_spec("trms"), _stamps(steps, jitter_ns))
    assert rate.ok
    if problem is None:
        assert rule.ok, rule.detail
        assert f", {missed} missed sample" in rule.detail
    else:
        assert not rule.ok
        assert problem in rule.detail


def test_stamps_taken_at_receipt_of_a_batch_fail_as_a_burst() -> None:
    """A link that delivers 40 frames at once, stamped on receipt: 40 stamps a few us
    apart, then a gap of 40 Ts. Not jitter: the places on the grid are shared."""
    places = np.arange(1000) // 40 * 40 + (np.arange(1000) % 40) * 0.002
    rate, rule = check_stamps(rig_spec("trms"), _stamps(list(np.diff(places))))
    assert not rule.ok
    assert "972 stamps in a place on the grid already taken" in rule.detail
    assert "2.4 % of steps within 25 % of a whole number of Ts" in rule.detail
    assert not rate.ok


def _msgs(spec, stamps, received, values):
    return [SensorMsg(t, spec.rig.encoder_joints, tuple(v), r)
            for t, r, v in zip(stamps, received, values, strict=True)]


@pytest.mark.parametrize(("offset_s", "live", "ok", "warning", "said"), [
    (0.0008, True, True, False, "median receipt - stamp 0.80 ms"),
    # CLOCK_MONOTONIC stamps: 1.8e9 s off the wall clock (was: a WARN).
    (1.8e9, True, False, False, "median receipt - stamp 1.8e+09 s, expected within [-2, 100]"),
    (-0.5, True, False, False, "ahead of their receipt"),      # 0.5 s in the future
    (1.8e9, False, True, True, "not a live back end's clock"),  # a lock-step replay
])
def test_a_live_back_ends_stamps_must_be_on_the_wall_clock(offset_s, live, ok, warning,
                                                           said) -> None:
    spec = rig_spec("trms")
    stamps = _stamps([1.0] * 999)
    enc = _msgs(spec, stamps, [t + round(offset_s * 1e9) for t in stamps], [(0.0, 0.0)] * 1000)
    (result,), lag = check_stamp_clock(enc, live)
    assert (result.ok, result.warning) == (ok, warning), result.detail
    assert said in result.detail
    assert_allclose(lag, offset_s, rtol=1e-6)


@pytest.mark.parametrize(("batch", "late_ms", "ok", "warning"), [
    (1, 0.5, True, False),         # each sample on its own, half a millisecond late
    (40, 0.5, False, False),       # 40 frames at a time: a USB-serial latency timer
    (1, 30.0, False, False),       # every sample 30 ms late: a quarter of max_sample_age
    (1, 3.0, True, False),
])
def test_delivery_is_judged_on_latency_and_batches(batch, late_ms, ok, warning) -> None:
    spec = rig_spec("trms")
    stamps = _stamps([1.0] * 999)
    # Each sample received when the last of its batch was taken, plus the latency.
    received = [stamps[min((k // batch + 1) * batch - 1, 999)] + round(late_ms * 1e6) + k
                for k in range(1000)]
    (result,) = check_delivery(spec, _msgs(spec, stamps, received, [(0.0, 0.0)] * 1000))
    assert (result.ok, result.warning) == (ok, warning), result.detail
    assert f"largest {batch}" in result.detail


@pytest.mark.parametrize(("elevation", "motors_off", "ok", "warning", "said"), [
    (-219, True, True, False, "elevation -0.335942 rad at rest"),
    (0, True, False, False, "elevation 0 rad at rest with the motors off, expected -0.336"),
    (-219, False, True, True, "not checked: the motors were not off"),
])
def test_the_helicopters_rest_pose_is_checked_with_the_motors_off(elevation, motors_off, ok,
                                                                   warning, said) -> None:
    spec = rig_spec("heli3dof")
    q = 2 * np.pi / 4096
    stamps = _stamps([1.0] * 99)
    enc = _msgs(spec, stamps, stamps, [(elevation * q, 0.0, 7.0)] * 100)
    (result,) = check_rest_pose(spec, enc, motors_off)
    assert (result.ok, result.warning) == (ok, warning), result.detail
    assert said in result.detail


def test_a_free_joint_has_no_bound_and_a_bounded_one_is_named_with_its_value() -> None:
    """The helicopter's travel turns freely (was failed: "encoder angles not finite or
    beyond 2 pi rad", naming neither joint nor value)."""
    spec = rig_spec("heli3dof")
    stamps = _stamps([1.0] * 99)
    q = 2 * np.pi / 8192
    free = {r.name: r for r in check_samples(spec, _msgs(spec, stamps, stamps,
                                             [(0.0, 0.0, 9000 * q)] * 100), [], 90)}
    assert free["units"].ok, free["units"].detail
    bad = {r.name: r for r in check_samples(spec, _msgs(spec, stamps, stamps,
                                            [(0.0, 6.5, 0.0)] * 100), [], 90)}
    assert not bad["units"].ok
    assert "pitch 6.5 rad beyond +-6.28319 rad (100 samples)" in bad["units"].detail


@pytest.mark.parametrize(("steps", "ok", "warning"), [
    ([1.0] * 999, True, False),                       # a live back end, every sample
    ([1.0] * 359, True, True),                        # a slow replay: none missing, late
    ([1.0, 2.0] * 333, True, True),                   # a third of the instants missed
    ([3.0] * 300, False, False),                      # two thirds missed: FAIL
    ([1.0] * 40, False, False),                       # too few to judge
])
def test_the_samples_check_counts_missing_samples_on_the_stamps(steps, ok, warning) -> None:
    spec = rig_spec("trms")
    enc = [SensorMsg(t, spec.rig.encoder_joints, (0.0, 0.0)) for t in _stamps(steps)]
    tach = [SensorMsg(m.stamp_ns, spec.rig.tacho_joints, (0.0, 0.0)) for m in enc]
    results = {r.name: r for r in check_samples(spec, enc, tach, 900)}
    assert (results["samples"].ok, results["samples"].warning) == (ok, warning), results
    # Judged, the rest is checked too; too few, nothing else is claimed.
    assert ("stamps" in results) == ok


@pytest.mark.parametrize(("arrivals", "given_up_at"), [
    ([], 30.0),                               # nothing: the wait bounds the first sample
    ([29.9, 29.91, 29.92], 30.92),            # a late start: judged on what follows
    ([2.0, 2.1, 9.0], 30.0),                  # gaps inside the wait: the wait holds
    ([29.0, 40.0], 30.0),                     # quiet for more than a second: given up
])
def test_a_back_end_slow_to_start_is_waited_for_past_the_first_samples(arrivals,
                                                                       given_up_at) -> None:
    """The idle flake of issue 28: a bag replay on a loaded machine sent its first samples
    just before the 30 s deadline and was failed with "8 encoder samples within 30 s"."""
    first = FirstSamples(0.0, 30.0)
    for now in np.arange(0.0, 60.0, 0.01):
        if first.expired(now, sum(t <= now for t in arrivals)):
            break
    assert_allclose(now, given_up_at, atol=0.011)


def contract_check(ros_env, rig: str, backend: list[str], *extra: str) -> dict[str, dict]:
    """Run ``contract_check RIG --launch BACKEND --json``; the results by check name."""
    res = subprocess.run([sys.executable, "-m", "rotor_driver.contract_check_node", rig,
                          "--launch", shlex.join(backend), "--json", *extra], env=ros_env,
                         cwd=ROOT, capture_output=True, text=True, timeout=240, check=False)
    assert res.returncode in (0, 1), res.stderr
    results = {r["name"]: r for r in json.loads(res.stdout)}
    assert (res.returncode == 0) == all(r["ok"] for r in results.values())
    return results


def _failed(results: dict[str, dict]) -> dict[str, str]:
    return {name: r["detail"] for name, r in results.items() if not r["ok"]}


def _node(module: str, rig: str, *args: str) -> list[str]:
    return [sys.executable, "-m", module, "--ros-args", "--params-file",
            str(CONFIG / f"{rig}.yaml"), *args]


@pytest.mark.parametrize(("rig", "module"), [
    pytest.param("trms", "rotor_plant.trms.node", marks=pytest.mark.smoke),
    ("heli3dof", "rotor_plant.heli3dof.node")])
def test_emulators_pass_the_whole_check(rig, module, ros_env) -> None:
    results = contract_check(ros_env, rig, _node(module, rig))
    assert not _failed(results), _failed(results)
    for name in ("topics", "qos", "joint_names", "rate", "stamps", "quantisation",
                 "diagnostics_keys", "clamping", "reject_nonfinite", "reject_length",
                 "watchdog", "watchdog_recovery", "clean_exit"):
        assert name in results
    assert ("pairing" in results) == (rig == "trms")


@pytest.mark.parametrize("rig", ["trms", "heli3dof"])
@pytest.mark.slow
def test_bag_replay_passes_the_sensor_half(rig, ros_env, recorded_runs) -> None:
    bag = recorded_runs(rig).bag              # the suite's shared lock-step run of the rig
    replay = [sys.executable, "-m", "rotor_bag.replay_node", "--ros-args", "-p",
              f"bag:={bag}", "-p", "wait_for_subscribers:=1", "-p", "rate:=1.0"]
    results = contract_check(ros_env, rig, replay, "--sensors-only")
    assert not _failed(results), _failed(results)
    assert "watchdog" not in results
    # Lock-step stamps count from 0: not the wall clock, said as a warning.
    assert results["stamp_clock"]["warning"]


def test_the_udp_example_driver_and_its_firmware_pass_the_whole_check(ros_env) -> None:
    """The example over a real I/O boundary (docs/drivers.md): one command starts the
    firmware and the driver; SIGINT stops both, exit code 0."""
    pair = [sys.executable, "-m", "rotor_compose.bringup.udp_pair", "--ros-args", "-p",
            "connect_timeout:=150.0"]
    # Two processes to start on a possibly loaded machine: a longer first-sample wait.
    results = contract_check(ros_env, "trms", pair, "--wait", "150")
    assert not _failed(results), _failed(results)
    for name in ("pairing", "quantisation", "stamp_clock", "watchdog", "clean_exit"):
        assert results[name]["ok"], results[name]
        assert not results[name]["warning"], results[name]


def test_a_short_kit_driver_stamped_with_acquisition_time_passes(ros_env) -> None:
    results = contract_check(ros_env, "trms", [sys.executable, str(KIT_DRIVER)])
    assert not _failed(results), _failed(results)


@pytest.mark.parametrize(("rig", "broken", "reasons"), [
    ("trms", "ignores_commands", {"command_applied", "clamping", "watchdog",
                                  "watchdog_recovery"}),
    ("trms", "no_watchdog", {"watchdog"}),
    ("trms", "no_clamping", {"clamping"}),
    ("trms", "wrong_stamps", {"stamps"}),
    # Issue 23: what the check passed and must fail.
    pytest.param("trms", "wrong_limits", {"clamping"}, marks=pytest.mark.slow),  # -5..3.4 V
    pytest.param("trms", "slow_watchdog", {"watchdog"}, marks=pytest.mark.slow),  # 0.35 s
    pytest.param("trms", "monotonic_stamps", {"stamp_clock"}, marks=pytest.mark.slow),
    pytest.param("trms", "future_stamps", {"stamp_clock"}, marks=pytest.mark.slow),  # +0.5 s
    pytest.param("trms", "batched", {"delivery"}, marks=pytest.mark.slow),      # 40 at a time
    pytest.param("trms", "receipt_stamps", {"rate", "stamps", "delivery"},
                 marks=pytest.mark.slow),
    pytest.param("heli3dof", "no_rest_offset", {"rest_pose"}, marks=pytest.mark.slow),
    # ... and what it failed and must pass: wake-up jitter of the acquisition stamps; the
    # helicopter's travel past 2 pi (the honest helicopter).
    pytest.param("trms", "jitter", set(), marks=pytest.mark.slow),
    pytest.param("heli3dof", "none", set(), marks=pytest.mark.slow),
])
def test_broken_drivers_fail_for_their_reason(rig, broken, reasons, ros_env) -> None:
    results = contract_check(ros_env, rig, [sys.executable, str(KIT_DRIVER), "--rig", rig,
                                            "--break", broken])
    assert reasons <= set(_failed(results)), _failed(results)
    # ... and for nothing unrelated. A kit driver at normal priority starved by a loaded
    # machine (no SCHED_FIFO in CI) misses samples, which the check rightly reports
    # (`samples` below 90 % present, FAIL below 50 %: measured 43 % beside two hogs and
    # two other test workers); that is the machine's, not the break's.
    unrelated = set(_failed(results)) - reasons
    if results["samples"]["warning"] or not results["samples"]["ok"]:
        unrelated -= {"samples", "rate"}
    assert not unrelated, _failed(results)
    if rig == "heli3dof":
        assert "rest_pose" in results, results
        assert results["units"]["ok"], results["units"]
