"""Concurrent suites on one host never share a ROS domain, and stay within 1-101."""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import DOMAINS, ROOT, claim_domain, release_domain


@pytest.mark.process
def test_a_held_domain_is_not_given_to_another_process() -> None:
    held = [claim_domain() for _ in range(3)]
    try:
        code = ("import sys; sys.path.insert(0, 'test'); from conftest import claim_domain; "
                "print(claim_domain()[0])")
        out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                             text=True, timeout=60, check=True).stdout
        other = int(out.strip())
        mine = {d for d, _ in held}
        assert len(mine) == 3
        assert other not in mine
        assert all(d in DOMAINS for d in (*mine, other))
        assert DOMAINS.start >= 1
        assert DOMAINS.stop - 1 <= 101
    finally:
        for _, fd in held:
            release_domain(fd)


def test_a_released_domain_can_be_claimed_again() -> None:
    # Claims one domain, not all of them: a test holding every domain would stall
    # every other suite on the host (and leak them all if one claim timed out).
    # The scan starts at the same place for the same process, so the first free
    # domain, once released, is the one claimed again.
    domain, fd = claim_domain()
    release_domain(fd)
    again, fd = claim_domain()
    release_domain(fd)
    assert again == domain
