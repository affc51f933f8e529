"""rotor_base.answers: which sample each unstamped command answers, as rig's monitor and
bag_review pair them (docs/controllers.md)."""

from __future__ import annotations

import pytest

from rotor_base.answers import AnswerPairing


def _feed(pairing: AnswerPairing, events: str) -> dict[int, str]:
    """Events as text: ``s`` a sample (stamped 0, 1, ...), ``a`` an answer (named a0, ...)."""
    k_s = k_a = 0
    for e in events:
        if e == "s":
            pairing.sample(k_s)
            k_s += 1
        else:
            pairing.answer(f"a{k_a}")
            k_a += 1
    return pairing.answers


@pytest.mark.parametrize("events", [
    "sasasa",        # each answer after its sample
    "assasa",        # the first answer before the first sample (the CI run of stop 34)
    "asasas",        # every answer before its sample, all run long
    "sassaa",        # an answer after the next sample
    "sasaas",        # the answer to 2 before sample 2
])
def test_in_lockstep_the_ith_command_answers_the_ith_sample(events: str) -> None:
    assert _feed(AnswerPairing(lockstep=True), events) == {0: "a0", 1: "a1", 2: "a2"}


def test_in_lockstep_a_sample_not_yet_answered_has_no_command() -> None:
    assert _feed(AnswerPairing(lockstep=True), "sasas") == {0: "a0", 1: "a1"}


def test_in_real_time_a_command_answers_the_newest_sample() -> None:
    # a0 before any sample answers none; sample 1 got no answer; a2 and a3 both answer 2
    # (the later one counts, as the plant applies the newest command).
    assert _feed(AnswerPairing(lockstep=False), "asassaa") == {0: "a1", 2: "a3"}
