"""Whether a run's bag holds every sample the plant sent (``rig --bag``)."""

from __future__ import annotations

from pathlib import Path

from rotor_base import contract
from rotor_compose.bringup.graph_run import last_word


def recording_gaps(path: str | Path, plant: dict[str, str], namespace: str, mode: str,
                   ts: float = 0.002) -> list[str]:
    """What the bag at ``path`` lacks of the run's samples, one text per topic (empty: it
    holds them all).

    The plant's topics (encoders, tachometers) must hold every sample the plant says it
    sent (``plant``: its diagnostics ``samples``, ``first_stamp``, ``last_stamp``),
    from the first to the last. Only the plant's last word counts (``finished`` true, or
    an ``error``): an earlier message undercounts, and a bag checked against it would be
    said to lack samples it holds. In lock-step the plant skips none, so the missing stamps
    are on the grid ``first + k Ts`` and named; in real time (the plant skips samples it
    could not take in time, ``missed_samples``) the count is compared. When ``plant`` is
    not the last word, the plant's final diagnostics recorded in the bag are used.
    """
    from rotor_bag.figures import last_diagnostics, named_series
    from rotor_bag.reader import BagError, read_bag

    try:
        bag = read_bag(path)
    except BagError as err:
        return [f"cannot be read: {err}"]
    if not last_word(plant):
        # The monitor missed it (starved, or the plant's exit outran it): the plant's own
        # final message, recorded by the recorder, is as good; a bag cannot forge it.
        recorded = last_diagnostics(bag, namespace, ": plant")
        plant = recorded if last_word(recorded) else plant
    try:
        samples, first, last = (int(plant[k]) for k in ("samples", "first_stamp",
                                                         "last_stamp"))
    except (KeyError, ValueError):
        return ["the plant's account of its samples (its diagnostics) was not seen: the bag "
                "could not be checked"]
    if not last_word(plant):
        return [f"the plant's final account of its samples (its last diagnostics) was not "
                f"seen, only one of {samples} samples: the bag could not be checked"]
    out = [] if bag.complete else [f"not closed: {bag.problem}"]
    step = round(ts * 1e9)
    for name in (contract.TOPIC_ENCODERS, contract.TOPIC_TACHOMETERS):
        topic = f"{namespace}/{name}"
        if name == contract.TOPIC_TACHOMETERS and topic not in bag.types:
            continue                     # a rig without tachometers
        try:
            stamps, _ = named_series(bag, topic)
        except BagError as err:
            out.append(f"{topic}: {err}")
            continue
        held = {int(x) for x in stamps if first <= int(x) <= last}
        if len(held) >= samples:
            continue
        text = f"{topic} holds {len(held)} of the {samples} samples the plant sent"
        text += _where(held, first, last, step, mode)
        out.append(text)
    return out


def _where(held: set[int], first: int, last: int, step: int, mode: str) -> str:
    """Where the missing samples are: in lock-step (rig time: first + k Ts, none skipped)
    the missing grid stamps, named; in real time how far the held ones are from the
    plant's first and last sample (wall-clock stamps)."""
    text = ""
    if mode == "lockstep":
        have = {round((x - first) / step) for x in held}
        runs: list[list[int]] = []
        for k in sorted(set(range(round((last - first) / step) + 1)) - have):
            if runs and k == runs[-1][1] + 1:
                runs[-1][1] = k
            else:
                runs.append([k, k])
        named = ", ".join(f"{(first + a * step) * 1e-9:.3f}-{(first + b * step) * 1e-9:.3f}"
                          f" s ({b - a + 1})" for a, b in runs[:4])
        text += f"; missing: {named}{', ...' if len(runs) > 4 else ''}"
    elif held:
        if min(held) > first:
            text += f"; none in the first {(min(held) - first) * 1e-9:.3f} s"
        if max(held) < last:
            text += f"; none in the last {(last - max(held)) * 1e-9:.3f} s"
    return text
