"""The identifier's input pairing (rotor_ident.pairing): each sample gets the input that
answered the sample before it, however the topics interleave."""

from __future__ import annotations

import pytest

from rotor_ident.pairing import InputPairing

A0, A1, A2 = (0.1, 0.0, 0.0), (0.2, 0.0, 0.0), (0.3, 0.0, 0.0)


@pytest.mark.parametrize("state_first", [True, False])
def test_a_sample_gets_the_answer_to_the_previous_one(state_first: bool) -> None:
    p = InputPairing()
    (s0,) = p.sample(0, A0)
    assert s0.u_held == (0.0, 0.0)
    p.state(0, 0.0, 0.0, 1.0, 1.0)            # a model-following controller answers
    p.sample(2, A1)
    if state_first:
        assert p.state(2, 0.01, 0.02, 3.0, 1.0) == []
        (s1,) = p.sample(4, A2)
    else:
        assert p.sample(4, A2) == []          # waits for the answer to sample 2
        (s1,) = p.state(2, 0.01, 0.02, 3.0, 1.0)
    assert s1.ns == 4
    assert s1.angles == A2
    assert s1.u_held == (4.0, 2.0)            # u1 = Vf + Vb, u2 = Vf - Vb
    assert s1.errors == (0.01, 0.02)


def test_without_a_model_following_controller_the_latest_command_stands_in() -> None:
    p = InputPairing()
    p.sample(0, A0)
    p.command(2.0, 1.0)
    (s1,) = p.sample(2, A1)
    assert s1.u_held == (3.0, 1.0)
    assert p.unpaired == 0


def test_a_controller_that_stops_answering_is_bridged_and_counted() -> None:
    p = InputPairing(max_pending=3)
    p.sample(0, A0)
    p.state(0, 0.0, 0.0, 1.0, 1.0)
    p.sample(2, A1)
    p.command(2.5, 2.5)
    released = [s for k in range(4) for s in p.sample(4 + 2 * k, A2)]
    assert [s.ns for s in released] == [4, 6, 8, 10][: len(released)]
    assert released
    assert released[0].u_held == (5.0, 0.0)
    assert p.unpaired >= 1


def test_a_lost_answer_is_not_waited_for_once_a_later_one_came() -> None:
    """The controller's answers come in order on one reliable topic: an answer to a later
    sample means the one waited for was lost (a reader not yet matched with the writer
    drops it). The pairing goes on at once with the latest command, counted, instead of
    holding up to 50 samples for it."""
    p = InputPairing()
    p.sample(0, A0)
    p.state(0, 0.0, 0.0, 1.0, 1.0)
    (s1,) = p.sample(2, A1)                   # paired with the answer to 0
    assert s1.u_held == (2.0, 0.0)
    p.command(1.5, 0.5)                       # the answer to sample 2 is lost
    assert p.sample(4, A2) == []              # waits: the answer may be on its way
    (s2,) = p.state(4, 0.01, 0.02, 3.0, 1.0)  # the answer to 4 came: 2's never will
    assert (s2.ns, s2.u_held) == (4, (2.0, 1.0))
    assert p.unpaired == 1
    (s3,) = p.sample(6, A2)                   # and from there on, paired by stamp
    assert s3.u_held == (4.0, 2.0)
