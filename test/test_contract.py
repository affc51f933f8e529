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
    check_samples,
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
    ([1.0] * 6 + [0.0] + [1.0] * 493, 0, "1 steps not increasing", None),   # a repeated stamp
    ([1.0] * 480 + [0.3, 1.7] * 10, 0, "shorter than 0.5 Ts", None),        # a burst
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


@pytest.mark.parametrize(("broken", "reasons"), [
    ("ignores_commands", {"command_applied", "watchdog", "watchdog_recovery"}),
    ("no_watchdog", {"watchdog"}),
    ("no_clamping", {"clamping"}),
    ("wrong_stamps", {"stamps"}),
])
def test_broken_drivers_fail_for_their_reason(broken, reasons, ros_env) -> None:
    results = contract_check(ros_env, "trms", [sys.executable, str(KIT_DRIVER),
                                               "--break", broken])
    assert reasons <= set(_failed(results)), _failed(results)
    # ... and for nothing unrelated.
    assert not set(_failed(results)) - reasons, _failed(results)
