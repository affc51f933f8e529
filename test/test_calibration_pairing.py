"""rotor_calibrate pairs commands with samples by stamps, and tolerates bursty and lossy
delivery (issue 24, point 1): bags rewritten from the suite's recorded runs with the
samples delivered two at a time and messages lost, on purpose."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer

from rotor_bag.reader import read_bag
from rotor_base import registry
from rotor_compose.calibration.data import load_record, pair_by_publish_order


def _rewrite(src: Path, dst: Path, rig: str, *, drop_state: bool, seed: int = 0) -> Path:
    """``src``'s messages in a new bag: a third of the sample pairs (2i, 2i+1) delivered
    back to back (sample 2i published just before 2i+1, its answer after 2i+1), 1 % of
    the encoder samples and of the commands lost; with ``drop_state`` no controller
    state topic (a user's controller)."""
    bag = read_bag(src)
    ns = registry.rig_entry(rig).contract.namespace
    enc, cmd = f"{ns}/encoders", f"{ns}/motor_voltage"
    state = f"{ns}/{registry.law_entry(registry.rig_entry(rig).laws[0]).answers[0]}"
    rng = np.random.default_rng(seed)
    msgs = {t: list(m) for t, m in bag.messages.items()}
    e_pub = [m[1] for m in msgs[enc]]
    c_new = []
    for log, pub, data in msgs[cmd]:
        k = int(np.searchsorted(e_pub, pub, side="right")) - 1     # the sample it answers
        if 0 <= k < len(e_pub) - 1 and k % 2 == 0 and k % 6 == 0:
            pub = e_pub[k + 1] + 50_000                              # after the burst
        c_new.append((log, pub, data))
    e_new = []
    for k, (log, pub, data) in enumerate(msgs[enc]):
        if k % 6 == 0 and k + 1 < len(e_pub):
            pub = e_pub[k + 1] - 100_000                             # delivered with k+1
        e_new.append((log, pub, data))
    msgs[enc] = [m for m in e_new if rng.random() >= 0.01]
    msgs[cmd] = sorted((m for m in c_new if rng.random() >= 0.01), key=lambda m: m[1])
    if drop_state:
        del msgs[state]
    return _write(dst, bag, msgs)


def _write(dst: Path, bag, msgs: dict[str, list[tuple[int, int, bytes]]]) -> Path:
    """A bag of ``msgs`` (per topic: log time, publish time, bytes), with ``bag``'s
    schemas."""
    with dst.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        for topic, items in msgs.items():
            name, encoding, text = bag.schemas[topic]
            channel = w.register_channel(topic, "cdr",
                                         w.register_schema(name, encoding, text))
            for log, pub, data in items:
                w.add_message(channel, log_time=log, data=data, publish_time=pub)
        w.finish()
    return dst


def _u_by_stamp(record) -> dict[float, tuple[float, ...]]:
    return {round(t, 6): tuple(u) for t, u, ok in zip(record.t, record.u, record.valid,
                                                      strict=True) if ok}


@pytest.mark.slow
@pytest.mark.parametrize("rig", ["trms", "heli3dof"])
@pytest.mark.parametrize("drop_state", [False, True], ids=["state stamps", "publish order"])
def test_bursty_lossy_delivery_keeps_every_pair_right(rig, drop_state, recorded_runs,
                                                      tmp_path) -> None:
    """Every usable sample of the damaged bag has the command the intact bag pairs with
    it (by publish order all but those a lost command shifted), and little more than
    what was lost is unusable: with the old rule (the last command published
    between a sample and the next) a third of the burst-delivered samples had none and
    the next sample's command was taken for theirs."""
    src = recorded_runs(rig).bag
    mcap = next(Path(src).glob("*.mcap")) if Path(src).is_dir() else Path(src)
    intact = load_record(src, rig)
    assert intact.paired_by.startswith("stamps of ")
    assert intact.valid.mean() > 0.999
    if drop_state:
        # The intact lock-step bag pairs the same by publish order.
        by_order = load_record(_rewrite_plain(mcap, tmp_path / "order.mcap", rig), rig)
        assert by_order.paired_by == "publish order"
        assert _u_by_stamp(by_order) == _u_by_stamp(intact)

    damaged = load_record(_rewrite(mcap, tmp_path / "bursty.mcap", rig,
                                   drop_state=drop_state), rig)
    assert damaged.paired_by == ("publish order" if drop_state else intact.paired_by)
    want = _u_by_stamp(intact)
    got = _u_by_stamp(damaged)
    assert got, "no usable sample"
    bad = [t for t in got if got[t] != want[t]]
    if drop_state:
        # Without stamps a command lost from a burst moves the burst's next answer onto
        # its sample (measured: 3 of 3885 usable samples on both rigs): the documented
        # limit of the publish-order rule.
        assert len(bad) <= 0.002 * len(got), (len(bad), len(got))
    else:
        assert not bad, (len(bad), len(got), bad[:5])
    # 1 % of the samples lost costs their predecessors' usability; 1 % of the commands
    # lost costs their samples by publish order (and nothing by the state's stamps).
    assert damaged.valid.mean() > 0.96, damaged.unusable
    assert damaged.unusable["next_sample"] > 0
    assert (damaged.unusable["command"] > 0) == drop_state


def _rewrite_plain(src: Path, dst: Path, rig: str) -> Path:
    """``src`` without its controller state topic, nothing else changed."""
    bag = read_bag(src)
    state = (f"{registry.rig_entry(rig).contract.namespace}/"
             f"{registry.law_entry(registry.rig_entry(rig).laws[0]).answers[0]}")
    return _write(dst, bag, {t: m for t, m in bag.messages.items() if t != state})


def test_the_publish_order_rule_answers_a_burst_in_order() -> None:
    """Samples 0, (1, 2 together), 3; commands after each, two after the burst."""
    samples = np.array([0, 2_000, 2_050, 6_000])
    commands = np.array([500, 2_500, 2_600, 6_500, 6_700])
    assert pair_by_publish_order(samples, commands, 1_000).tolist() == [0, 1, 2, 4]
    # A command before any sample answers none; a sample without one gets -1.
    assert pair_by_publish_order(samples, np.array([-5, 2_500]), 1_000).tolist() == \
        [-1, 1, -1, -1]
    assert pair_by_publish_order(np.zeros(0, dtype=np.int64), commands, 1_000).size == 0


def test_too_few_windows_names_the_usable_share_and_the_longest_stretch() -> None:
    """A helicopter bag whose usable samples never last a window (1 s): the error says
    how much was usable and for how long at a stretch, not only 'on a stop?'."""
    from conftest import CONFIG

    from rotor_base.errors import ConfigError
    from rotor_base.paramspec import load_ros_params
    from rotor_compose.calibration.data import RigRecord
    from rotor_compose.calibration.heli import HeliCalibration

    n = 5000
    valid = np.ones(n, dtype=bool)
    valid[::250] = False                                   # broken every 0.5 s
    rec = RigRecord(Path("broken.mcap"), "heli3dof", np.arange(n) * 0.002,
                    np.full((n, 3), 0.1), np.full((n, 2), 2.0), valid)
    fit = HeliCalibration([rec], load_ros_params(CONFIG / "heli3dof.yaml", "heli3dof_node"))
    with pytest.raises(ConfigError, match=r"0 usable windows for the elevation axis: .*"
                       r"broken\.mcap: 99\.6 % usable, longest stretch 0\.50 s"):
        fit.fit()
