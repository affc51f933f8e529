"""Reviewing bags as a control engineer does: rosbag2's folder layout, one vocabulary of
figures, lost samples told from jitter, named CSV columns, runs compared (no DDS here;
test_recording.py records real runs)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import ROOT, run_cli
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from rotor_bag import layout
from rotor_bag.figures import lost_samples, review
from rotor_bag.prediction import Prediction, format_fit, residual_figures
from rotor_bag.reader import read_bag
from rotor_bag.review import export_csv
from rotor_bag.review import main as review_main
from rotor_bag.writer import BagExistsError, BagWriter, QosDescription
from rotor_base import vocabulary
from rotor_base.metrics import regulation_summary, tracking_summary


def _joint(k: int, names=("pitch", "yaw"), period_ns: int = 2_000_000) -> bytes:
    msg = JointState(name=list(names), position=[0.001 * k, -0.002 * k],
                     velocity=[float(k), 2.0 * k] if "main_rotor" in names else [])
    ns = period_ns * k
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    return serialize_message(msg)


def _bag(path: Path, samples=range(100), jitter_ns: int = 0) -> Path:
    """A small TRMS-like bag: encoders (the given sample indices), tachometers, voltages,
    diagnostics."""
    w = BagWriter(path)
    w.add_topic("/trms/encoders", "sensor_msgs/msg/JointState", [QosDescription()])
    w.add_topic("/trms/tachometers", "sensor_msgs/msg/JointState", [QosDescription()])
    w.add_topic("/trms/motor_voltage", "std_msgs/msg/Float64MultiArray", [QosDescription()])
    w.add_topic("/trms/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", [QosDescription()])
    t0 = 1_700_000_000_000_000_000
    for k in samples:
        # Receive times: on the grid, every 10th sample late by jitter_ns (a busy reader).
        recv = t0 + 2_000_000 * k + (jitter_ns if k % 10 == 0 else 0)
        w.write("/trms/encoders", _joint(k), recv, recv)
        w.write("/trms/tachometers", _joint(k, ("main_rotor", "tail_rotor")), recv, recv)
        w.write("/trms/motor_voltage", serialize_message(Float64MultiArray(
            data=[1.0 + 0.01 * k, -0.5])), recv + 1000, recv + 1000)
    diag = DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.WARN, name="trms_node: plant", message="ok",
        values=[KeyValue(key="samples", value="100")])])
    w.write("/trms/diagnostics", serialize_message(diag), t0, t0)
    w.close()
    return path


# ------------------------------------------------------------------ rosbag2's folder layout
def test_a_folder_bag_is_rosbag2s_layout_and_reads_as_its_file(tmp_path) -> None:
    folder = _bag(tmp_path / "run")
    assert sorted(p.name for p in folder.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run_0.mcap"]
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in info["topics_with_message_count"]}
    assert counts == {"/trms/encoders": 100, "/trms/tachometers": 100,
                      "/trms/motor_voltage": 100, "/trms/diagnostics": 1}
    assert info["message_count"] == 301
    qos = info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"]
    assert isinstance(qos, list)
    assert qos[0]["reliability"] == "reliable"
    by_folder, by_file = read_bag(folder), read_bag(folder / "run_0.mcap")
    assert by_folder.complete
    assert by_folder.messages == by_file.messages


def test_a_single_file_bag_stays_available(tmp_path) -> None:
    path = _bag(tmp_path / "run.mcap")
    assert path.is_file()
    assert not (tmp_path / "metadata.yaml").exists()
    assert read_bag(path).count("/trms/encoders") == 100


@pytest.mark.process
def test_bag_review_exit_codes_are_the_command_lines(tmp_path) -> None:
    """The exit-code contract from a real command line (the other cases run ``main`` in
    this process): 0 for a review, 2 and one line for what is not a bag, 3 for a bag that
    was never closed."""
    def cli(path: Path) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "rotor_bag.review", str(path)],
                              capture_output=True, text=True, timeout=120, check=False)

    ok = cli(_bag(tmp_path / "ok"))
    assert (ok.returncode, ok.stderr) == (0, "")
    (tmp_path / "notes.mcap").write_text("just some notes\n")
    bad = cli(tmp_path / "notes.mcap")
    assert bad.returncode == 2
    assert len(bad.stderr.splitlines()) == 1
    assert bad.stderr.startswith("bag_review: ")
    folder = tmp_path / "killed"
    w = BagWriter(folder, chunk_size=1024)
    w.add_topic("/trms/encoders", "sensor_msgs/msg/JointState", [QosDescription()])
    for k in range(200):
        w.write("/trms/encoders", _joint(k), k, k)
    w.flush()
    killed = cli(folder)
    assert killed.returncode == 3, killed.stderr
    w.close()


def test_a_killed_folder_recording_is_read_from_its_one_mcap(tmp_path) -> None:
    """No metadata.yaml (rosbag2 writes it on close): the data file is still found."""
    folder = tmp_path / "killed"
    w = BagWriter(folder, chunk_size=1024)
    w.add_topic("/trms/encoders", "sensor_msgs/msg/JointState", [QosDescription()])
    for k in range(200):
        w.write("/trms/encoders", _joint(k), k, k)
    w.flush()                       # a hard kill now: no footer, no metadata.yaml
    res = run_cli(review_main, str(folder))
    assert res.returncode == 3, res.stderr
    assert "incomplete" in res.stderr
    w.close()


@pytest.mark.parametrize(("setup", "match"), [
    ("foreign_file", "holds files that are not a bag's"),
    ("plain_file", "not a bag folder"),
])
def test_overwrite_never_deletes_what_is_not_a_bag(tmp_path, setup: str, match: str) -> None:
    target = tmp_path / "home"
    if setup == "foreign_file":
        target.mkdir()
        (target / "thesis.tex").write_text("precious")
    else:
        target.write_text("precious")
    with pytest.raises(layout.BagLayoutError, match=match):
        BagWriter(target, overwrite=True)
    assert (target / "thesis.tex" if setup == "foreign_file" else target).read_text() == \
        "precious"


def test_overwrite_replaces_an_old_bag_folder_and_refuses_without_it(tmp_path) -> None:
    _bag(tmp_path / "run", samples=range(50))
    with pytest.raises(BagExistsError, match="exists"):
        BagWriter(tmp_path / "run")
    _bag_path = tmp_path / "run"
    w = BagWriter(_bag_path, overwrite=True)
    w.close()
    assert read_bag(_bag_path).messages == {}


@pytest.mark.parametrize(("content", "match"), [
    ("rosbag2_bagfile_information: {storage_identifier: sqlite3, "
     "relative_file_paths: [a.db3]}", "storage 'sqlite3'"),
    ("rosbag2_bagfile_information: {storage_identifier: mcap, "
     "relative_file_paths: [a_0.mcap, a_1.mcap]}", "split bags"),
    ("just: [unbalanced", "cannot be read"),
    ("- a list", "no rosbag2_bagfile_information"),
])
def test_review_of_a_lying_metadata_file_is_one_line(tmp_path, content: str,
                                                      match: str) -> None:
    folder = tmp_path / "a"
    folder.mkdir()
    (folder / "metadata.yaml").write_text(content)
    res = run_cli(review_main, str(folder))
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1
    assert match in res.stderr


# ------------------------------------------------------------------ one vocabulary
def test_docs_figures_md_is_generated_from_the_vocabulary() -> None:
    text = (ROOT / "docs" / "figures.md").read_text(encoding="utf-8")
    assert text == vocabulary.markdown(), "regenerate: python -m rotor_base.vocabulary " \
        "> docs/figures.md"


def test_every_figure_a_tool_reports_has_one_entry() -> None:
    t = np.arange(0, 6, 0.002)
    e = np.column_stack([np.exp(-t), 0.5 * np.exp(-t)])
    v = np.ones((len(t), 2))
    flags = {"event_in_run", "band", "event_time"}
    for s in (regulation_summary(t, e, v, np.zeros(len(t)), 1.0),
              tracking_summary(t, e, v, np.zeros(len(t)))):
        assert set(s) - flags <= set(vocabulary.BY_KEY), set(s) - set(vocabulary.BY_KEY)
    assert len(vocabulary.BY_KEY) == len(vocabulary.FIGURES)      # one name each


def test_fit_figures_of_a_prediction_are_named_and_mean_what_they_say() -> None:
    """``bag_review``'s fit figures: named in the vocabulary; an exact prediction fits
    100 %, the measured mean 0 %; samples a model did not predict (``nan``) do not count."""
    t = np.arange(0, 4, 0.002)
    y = np.column_stack([np.sin(t), 0.1 * np.cos(3 * t)])
    pred = y.copy()
    pred[:, 1] = y[500:, 1].mean()            # the mean over the predicted samples
    pred[:500] = np.nan                         # a lost stretch: not predicted
    pred[:500, 1] = 99.0                        # (one channel alone is not a sample)
    p = Prediction("m", "test", ("pitch", "yaw"), ("rad", "rad"), t, y, pred)
    f = residual_figures(p)
    assert {k for k in f if k.startswith("fit_")} <= set(vocabulary.BY_KEY)
    assert f["fit_samples"] == len(t) - 500
    np.testing.assert_allclose(f["fit_rms_residual"]["pitch"], 0.0, atol=1e-15)
    np.testing.assert_allclose(f["fit_percent"]["pitch"], 100.0, atol=1e-12)
    np.testing.assert_allclose(f["fit_percent"]["yaw"], 0.0, atol=1e-9)
    np.testing.assert_allclose(f["fit_rms_residual"]["yaw"], np.std(y[500:, 1]), rtol=1e-9)
    lines = format_fit({"how": "test", "predictions": [f], "problems": []})
    assert lines[1] == "    m (test), 1500 samples predicted"
    assert lines[2].split(":", 1)[0].strip() == vocabulary.BY_KEY["fit_rms_residual"].label


def test_a_run_that_ends_before_its_event_says_so() -> None:
    t = np.arange(0, 2, 0.002)
    s = regulation_summary(t, np.zeros((len(t), 2)), np.ones((len(t), 2)),
                           np.zeros(len(t)), 2.0)
    assert s["event_in_run"] is False
    assert s["rms_error"] == {"pitch": None, "yaw": None}
    text = "\n".join(vocabulary.format_figures(s))
    assert "before its event at t = 2 s" in text
    assert "not settled" not in text
    assert "peak |error|" not in text


def test_printed_figures_carry_their_units_and_event() -> None:
    t = np.arange(0, 12, 0.002)
    e = np.column_stack([0.1 * np.exp(-(t - 2).clip(0)) * (t >= 2), 0.0 * t])
    s = regulation_summary(t, e, np.ones((len(t), 2)), t > 11, 2.0)
    lines = vocabulary.format_figures(s)
    assert any(line.strip().startswith("rms error after the event:") and
               line.endswith("yaw 0.0000 rad") for line in lines)
    assert any("saturated:" in line and "8.3 % of samples" in line for line in lines)


# ------------------------------------------------------------------ bag figures
@pytest.mark.parametrize("missing", [0, 1, 7])
def test_lost_samples_count_the_stamp_grid_not_receive_jitter(tmp_path, missing: int) -> None:
    kept = [k for k in range(200) if not 50 <= k < 50 + missing]
    r = review(read_bag(_bag(tmp_path / "b", samples=kept, jitter_ns=20_000_000)))
    enc = r["topics"]["/trms/encoders"]
    assert enc["count"] == 200 - missing
    assert enc["lost_samples"] == missing
    assert enc["max_receive_gap"] >= 0.02               # 10x the period, yet nothing lost
    assert r["topics"]["/trms/motor_voltage"]["lost_samples"] is None   # no stamp
    assert r["topics"]["/trms/diagnostics"]["lost_samples"] is None     # not a grid


def test_lost_samples_of_a_stamp_grid() -> None:
    grid = np.arange(0, 1000, dtype=np.int64) * 2_000_000
    assert lost_samples(grid) == 0
    assert lost_samples(np.delete(grid, [3, 4, 500])) == 3
    assert lost_samples(grid[:2]) == 0


def test_csv_columns_are_named_by_joint_and_field_levels_are_numbers(tmp_path) -> None:
    bag = read_bag(_bag(tmp_path / "b"))
    written = {p.name: p for p in export_csv(bag, tmp_path / "csv")}

    def rows(name: str) -> list[dict[str, str]]:
        with written[name].open(encoding="utf-8") as f:
            return list(csv.DictReader(f))

    enc = rows("trms__encoders.csv")
    assert list(enc[0]) == ["log_time_ns", "stamp", "pitch", "yaw"]
    assert float(enc[10]["pitch"]) == pytest.approx(0.010)
    assert float(enc[10]["stamp"]) == pytest.approx(0.020)
    assert list(rows("trms__tachometers.csv")[0])[2:] == ["main_rotor", "main_rotor.velocity",
                                                          "tail_rotor", "tail_rotor.velocity"]
    assert list(rows("trms__motor_voltage.csv")[0]) == ["log_time_ns", "main", "tail"]
    diag = rows("trms__diagnostics.csv")[0]
    assert diag["level"] == "1"
    assert diag["samples"] == "100"
    assert diag["name"] == \
        "trms_node: plant"


def test_review_says_what_it_wrote(tmp_path) -> None:
    bag = _bag(tmp_path / "b")
    res = run_cli(review_main, str(bag), "--csv",
                          str(tmp_path / "csv"))
    assert res.returncode == 0, res.stderr
    assert f"wrote 4 CSV files in {tmp_path / 'csv'}/" in res.stderr


def test_two_bags_are_compared_side_by_side(tmp_path) -> None:
    a, b = _bag(tmp_path / "a"), _bag(tmp_path / "b.mcap", samples=range(150))
    res = run_cli(review_main, str(a), str(b),
                          "--json")
    assert res.returncode == 0, res.stderr
    reports = json.loads(res.stdout)
    assert [r["topics"]["/trms/encoders"]["count"] for r in reports] == [100, 150]
    res = run_cli(review_main, str(a), str(b))
    assert res.returncode == 0, res.stderr
    assert "2 bags compared" in res.stdout
    span = next(line for line in res.stdout.splitlines() if line.startswith("recording span"))
    assert span.split()[-2:] == [f"{99 * 0.002:.3f}", f"{149 * 0.002:.3f}"]


def _plant_diag(first_ns: int, last_ns: int, samples: int) -> bytes:
    return serialize_message(DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.OK, name="trms_node: plant", message="run finished",
        values=[KeyValue(key="samples", value=str(samples)),
                KeyValue(key="first_stamp", value=str(first_ns)),
                KeyValue(key="last_stamp", value=str(last_ns))])]))


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(head=st.integers(0, 80), tail=st.integers(0, 80),
       gaps=st.sets(st.integers(100, 300), max_size=20))
def test_lost_samples_count_the_head_and_tail_the_plant_sent(head, tail, gaps,
                                                             tmp_path_factory) -> None:
    """Before: samples missing before the first or after the last recorded stamp were
    not lost (297 said where 987 were missing; a recorder started by hand missed a run's
    first 68 samples with lost 0). The plant's diagnostics say what it sent."""
    n = 400
    kept = [k for k in range(head, n - tail) if k not in gaps]
    path = tmp_path_factory.mktemp("b") / "b.mcap"
    w = BagWriter(path)
    w.add_topic("/trms/encoders", "sensor_msgs/msg/JointState", [QosDescription()])
    w.add_topic("/trms/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
                [QosDescription()])
    for k in kept:
        w.write("/trms/encoders", _joint(k), k, k)
    w.write("/trms/diagnostics", _plant_diag(0, 0, 0), 0, 0)                 # no sample yet
    w.write("/trms/diagnostics", _plant_diag(0, 2_000_000 * 50, 51), 0, 0)   # mid-run
    w.write("/trms/diagnostics", _plant_diag(0, 2_000_000 * (n - 1), n), n, n)
    w.close()
    enc = review(read_bag(path))["topics"]["/trms/encoders"]
    assert enc["count"] == len(kept)
    assert enc["lost_samples"] == n - len(kept)


def test_lost_samples_without_the_plants_account_count_the_recorded_span(tmp_path) -> None:
    kept = [k for k in range(50, 150) if k != 99]
    enc = review(read_bag(_bag(tmp_path / "b", samples=kept)))["topics"]["/trms/encoders"]
    assert enc["lost_samples"] == 1
