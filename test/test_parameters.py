"""Parameters as users write them: integers for floats are numbers; what cannot be
right is refused in one line, exit code 2, naming the parameter, the value, what
was expected (and the file); a controller without a plant says where it listens."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from conftest import CONFIG, ros_args_in_process
from diagnostic_msgs.msg import DiagnosticArray
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rotor_base.errors import ConfigError
from rotor_base.paramspec import build, check_sections, load_ros_params
from rotor_plant.trms.rig import TrmsRigParams
from rotor_ros.params import _rcl_value, ros_arguments
from rotor_ros.qos import contract_qos


def _log(proc) -> list[str]:
    with open(proc.log_path, encoding="utf-8") as f:
        return [ln for ln in f.read().splitlines() if ln.strip()]


def _wait_log(proc, text: str, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if any(text in ln for ln in _log(proc)):
            return True
        if proc.poll() is not None:
            return any(text in ln for ln in _log(proc))
        time.sleep(0.05)
    return False


@pytest.mark.parametrize(("module", "params", "name", "value"), [
    ("rotor_plant.trms.node", "trms.yaml", "model.m_mr", 1),
    ("rotor_plant.trms.node", "trms.yaml", "plant_rate", 1000),
    ("rotor_plant.heli3dof.node", "heli3dof.yaml", "constants.M_c", 2),
    ("rotor_control.tsmc.node", "tsmc.yaml", "hold_time", 1),
    ("rotor_control.mfc.node", "mfc.yaml", "hold_time", 1),
    ("rotor_ident.rls_node", "rls.yaml", "max_trace", 1000),
])
def test_every_node_takes_an_integer_for_a_float(module, params, name, value, ros_env,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """``-p hold_time:=1`` is what a user types for 1.0 s: taken, as the float."""
    import importlib

    factory = getattr(importlib.import_module(module), FACTORY[module])
    with ros_args_in_process(ros_env, monkeypatch, module, "--params-file",
                             str(CONFIG / params), "-p", f"{name}:={value}",
                             realtime=module not in NO_REALTIME):
        node = factory()
        try:
            got = node.get_parameter(name).value
        finally:
            node.destroy_node()
    assert isinstance(got, float), type(got)
    assert got == value


def test_an_integer_in_the_yaml_file_ends_the_run(procs, tmp_path: Path) -> None:
    f = tmp_path / "int.yaml"
    f.write_text("/**:\n  ros__parameters:\n    stop_after: 1\n    command_timeout: 1\n")
    proc = procs.node("rotor_plant.trms.node", "-p", "stop_after:=1",
                      params_file=CONFIG / "trms.yaml")
    proc2 = procs.node("rotor_plant.trms.node", "-r", "__ns:=/other", "--params-file", str(f))
    # Each ends by itself, cleanly: the integer stop_after was taken (without it the
    # plant would run until stopped and the wait would time out).
    assert proc.wait(60) == 0
    assert proc2.wait(60) == 0


BAD = [
    # (node, params file, extra args, words the one line must hold)
    ("rotor_plant.trms.node", "trms.yaml", ["-p", "model.m_mr:=heavy"],
     ["model.m_mr", "'heavy'", "a finite number"]),
    ("rotor_plant.trms.node", "trms.yaml", ["-p", "mode:=3"], ["mode", "3", "one of"]),
    ("rotor_plant.trms.node", "trms.yaml", ["-p", "model.J_mr:=2e-8"], ["model.J_mr", "1e-06"]),
    ("rotor_plant.trms.node", "trms.yaml", ["-p", "model.m_mr:=1e300"], ["model.m_mr", "5]"]),
    ("rotor_plant.trms.node", "trms.yaml", ["-p", "disturbance.pitch:=[1.0, 0.2, 1e300]"],
     ["disturbance.pitch", "1e+300 N m"]),
    ("rotor_plant.heli3dof.node", "heli3dof.yaml",
     ["-p", "disturbance.travel:=[1.0, 0.2, -1e300]"], ["disturbance.travel", "N m"]),
    ("rotor_plant.trms.node", "trms.yaml", ["-p", "faults.encoder_glitch:=[1.0, 2.0, 7.0, 0.1]"],
     ["faults.encoder_glitch", "joint 7", "0..1"]),
    ("rotor_plant.heli3dof.node", "heli3dof.yaml",
     ["-p", "faults.encoder_glitch:=[1.0, 2.0, 3.0, 0.1]"], ["joint 3", "0..2"]),
    ("rotor_control.tsmc.node", None, [], ["linearization.A", "config/tsmc.yaml"]),
    ("rotor_plant.trms.node", "MISSPELLED", [], ["trms_nod", "misspelling", "trms_node"]),
    ("rotor_plant.trms.node", "OTHER_NODE", [], ["no section for node 'trms_node'"]),
    ("rotor_control.reference_node", None, ["-p", "reference_start:=sideways"],
     ["reference_start", "'sideways'", "'measured' or 'zero'"]),
    ("rotor_control.reference_node", None, ["-p", "reference.poles_travel:=[-1.0, -2.0]"],
     ["reference.poles_travel", "2 numbers", "expected 4"]),
]


# The nodes without a real-time thread (no realtime_priority to set).
NO_REALTIME = {"rotor_ident.rls_node", "rotor_control.reference_node"}

# What a node's main() builds (rotor_ros.runner.run_node calls it inside rclpy.init).
FACTORY = {"rotor_plant.trms.node": "make_node", "rotor_plant.heli3dof.node": "make_node",
           "rotor_control.tsmc.node": "TsmcNode", "rotor_control.mfc.node": "MfcNode",
           "rotor_ident.rls_node": "RlsNode", "rotor_control.reference_node": "ReferenceNode"}


def _argv(params: str | None, args: list[str], tmp_path: Path) -> list[str]:
    """The command line of a BAD row: its parameter file (or a lying one) and overrides."""
    if params == "MISSPELLED":
        f = tmp_path / "misspelled.yaml"
        f.write_text("trms_nod:\n  ros__parameters:\n    stop_after: 5\n")
        return ["--params-file", str(f)]
    if params == "OTHER_NODE":
        f = tmp_path / "other.yaml"
        f.write_text("tsmc_node:\n  ros__parameters:\n    hold_time: 0.1\n")
        return ["--params-file", str(f)]
    return (["--params-file", str(CONFIG / params)] if params else []) + args


@pytest.mark.parametrize(("module", "params", "args", "words"), BAD,
                         ids=[" ".join(b[2]) or str(b[1]) for b in BAD])
def test_bad_parameters_are_refused_naming_the_value_and_what_was_expected(
        module, params, args, words, ros_env, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Every row through the node's own declare-and-load path, in this process: the
    ConfigError its main() turns into the one line (the line itself and the exit code:
    the next test, a process per kind of refusal)."""
    import importlib

    factory = getattr(importlib.import_module(module), FACTORY[module])
    with (ros_args_in_process(ros_env, monkeypatch, module, *_argv(params, args, tmp_path),
                              realtime=module not in NO_REALTIME),
          pytest.raises(ConfigError) as err):
        factory().destroy_node()
    text = " ".join(str(err.value).split())
    assert all(w in text for w in words), text


# One process per kind of refusal: a bad value, a missing file, a lying file.
@pytest.mark.parametrize(("module", "params", "args", "words"), [BAD[0], BAD[8], BAD[9]],
                         ids=["bad value", "no file", "misspelled node"])
def test_bad_parameters_are_one_line_and_exit_2(module, params, args, words, procs,
                                                tmp_path: Path) -> None:
    proc = procs.node(module, *_argv(params, args, tmp_path))
    assert proc.wait(60) == 2
    lines = _log(proc)
    ours = [ln for ln in lines if "refusing to start" in ln]
    assert len(ours) == 1, lines
    assert all(w in ours[0] for w in words), ours[0]
    assert len(lines) == 1, lines


def test_a_controller_without_a_plant_says_where_it_listens(procs, ros_node) -> None:
    got: list[DiagnosticArray] = []
    ros_node.create_subscription(DiagnosticArray, "/foo/diagnostics", got.append,
                                 contract_qos())
    proc = procs.node("rotor_control.tsmc.node", "-r", "__ns:=/foo",
                      params_file=CONFIG / "tsmc.yaml")
    assert _wait_log(proc, "waiting for samples on /foo/encoders and /foo/tachometers", 60)
    assert ros_node.spin_until(lambda: len(got) >= 2, 30)
    for msg in got:                          # one status word, the same as the message's
        status = msg.status[0]
        values = {kv.key: kv.value for kv in status.values}
        assert status.message.startswith("no_data")
        assert values["status"] == "no_data"
    assert _wait_log(proc, "no sample yet on /foo/encoders, /foo/tachometers", 30)
    assert any("namespace '/foo'" in ln for ln in _log(proc))


def test_command_line_reading() -> None:
    files, overrides = ros_arguments(["prog", "-p", "x:=1", "--ros-args", "--params-file",
                                      "a.yaml", "-p", "stop_after:=3", "--param", "m:=[1, 2.5]",
                                      "--", "-p", "y:=2"])
    assert files == ["a.yaml"]
    assert overrides == [("stop_after", "3"), ("m", "[1, 2.5]")]
    assert _rcl_value("3") == 3
    assert _rcl_value("1e300") == 1e300
    assert _rcl_value("[1.0, 0.2, 1e300]") == [1.0, 0.2, 1e300]
    assert _rcl_value("true") is True
    assert _rcl_value("heavy") == "heavy"


# --- property-based: generated parameter files ---------------------------------------
_KNOWN = {"model.m_mr": (0.0, 5.0), "model.J_mr": (1e-6, 0.1), "stop_after": (0.0, 1e7),
          "model.l_m": (0.0, 2.0)}
_value = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                   st.text(max_size=8), st.booleans(), st.lists(st.floats(), max_size=3),
                   st.none())


@settings(max_examples=150, deadline=2000, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(section=st.sampled_from(["/**", "trms_node", "/trms/trms_node", "trms_nod", "/**/tms_node",
                                "tsmc_node", "rotor"]),
       key=st.sampled_from([*_KNOWN, "model.m_mrr", "modle.m_mr", "stop_afterr"]),
       value=_value)
def test_generated_parameter_files_build_or_fail_in_one_line(section, key, value,
                                                             tmp_path_factory) -> None:
    """Every file either builds the rig's parameters, with the value as given, or
    raises ConfigError with one line naming the culprit; never anything else."""
    import yaml

    from rotor_base.paramspec import split_params
    from rotor_plant.plant_params import PlantNodeParams

    path = tmp_path_factory.mktemp("gen") / "p.yaml"
    tree: dict = {}
    node = tree.setdefault(section, {}).setdefault("ros__parameters", {})
    head, _, tail = key.partition(".")
    (node.setdefault(head, {}).__setitem__(tail, value) if tail else node.__setitem__(key,
                                                                                    value))
    path.write_text(yaml.safe_dump(tree))
    try:
        flat = load_ros_params(path, "trms_node")
        sections, rest = split_params(TrmsRigParams, flat)
        rig = build(TrmsRigParams, sections)
        build(PlantNodeParams, rest)
    except ConfigError as err:
        text = str(err)
        assert "\n" not in text
        assert str(path) in text or key.split(".")[-1] in text or section in text
        return
    # Built: the section was read and the value is the one given, as a float.
    assert section in ("/**", "trms_node", "/trms/trms_node")
    assert key in _KNOWN
    lo, hi = _KNOWN[key]
    assert isinstance(value, (int, float))
    assert not isinstance(value, bool)
    assert lo <= value <= hi
    if key.startswith("model."):
        assert getattr(rig.model, key.split(".")[1]) == float(value)


def test_sections_of_a_shared_file() -> None:
    tree = {"/**": {}, "tsmc_node": {}}
    check_sections("f.yaml", tree, "trms_node", "/trms")   # /** applies; tsmc_node is other
    with pytest.raises(ConfigError, match="misspelling of 'trms_node'"):
        check_sections("f.yaml", {"/**": {}, "/trms/trms_nod": {}}, "trms_node", "/trms")
    with pytest.raises(ConfigError, match="no section for node 'trms_node'"):
        check_sections("f.yaml", {"/heli3dof/heli3dof_node": {}}, "trms_node", "/trms")
    check_sections("f.yaml", {"/*/trms_node": {}}, "trms_node", "/trms")


@pytest.mark.parametrize(("text", "value"), [
    ('"lockstep"', "lockstep"), ("'prbs'", "prbs"), ("lockstep", "lockstep"), ('"1"', "1"),
    ("3", 3), ("2.5", 2.5), ("true", True), ("[1, 2.5]", [1, 2.5]),
])
def test_an_override_is_typed_as_rcl_types_it(text: str, value: object) -> None:
    from rotor_ros.params import _rcl_value

    assert _rcl_value(text) == value
    assert type(_rcl_value(text)) is type(value)
