"""Every tool finds its shipped defaults in one place (rotor_base.resources)."""

from __future__ import annotations

import pytest
from conftest import CONFIG

from rotor_base.errors import ConfigError
from rotor_base.resources import default_config


@pytest.mark.parametrize("name", ["trms.yaml", "heli3dof.yaml", "fastdds_localhost.xml"])
def test_a_shipped_file_is_found_in_the_source_tree(name) -> None:
    assert default_config(name) == CONFIG / name


def test_a_file_that_is_not_shipped_is_named_in_the_error() -> None:
    with pytest.raises(ConfigError, match=r"'no_such_rig\.yaml' not found"):
        default_config("no_such_rig.yaml")
