"""Where the shipped files are: ``config/`` of the source tree, else the installed
package's share (``colcon build``: the ament index; ``pip install``: ``share/`` under the
interpreter's prefix). Every tool finds its defaults here."""

from __future__ import annotations

import sys
from pathlib import Path

from rotor_base.errors import ConfigError


def default_config(name: str) -> Path:
    """Path of the shipped config file ``name`` (for example ``"trms.yaml"``).

    Raises
    ------
    ConfigError
        Neither the source tree nor an installed ``rotor_plant`` share holds it.
    """
    here = Path(__file__).resolve().parent.parent / "config" / name
    if here.exists():
        return here
    # pip puts the package's data files under this interpreter's prefix (a venv without
    # ROS has no ament index): share/rotor_plant/config, as colcon does under its install.
    prefixed = Path(sys.prefix) / "share" / "rotor_plant" / "config" / name
    try:
        # ament_index_python is plain Python (no rclpy): an installed tree's share/.
        from ament_index_python.packages import get_package_share_directory
        shared = Path(get_package_share_directory("rotor_plant")) / "config" / name
    except (ImportError, LookupError, OSError) as err:
        # OSError: AMENT_PREFIX_PATH unset (no installed tree in this environment).
        if prefixed.exists():
            return prefixed
        raise ConfigError(f"config file '{name}' not found in the source tree or the "
                          "installed package share") from err
    if not shared.exists():
        if prefixed.exists():
            return prefixed
        raise ConfigError(f"config file '{name}' not found in the source tree or in "
                          f"{shared.parent}")
    return shared
