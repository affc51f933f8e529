"""rotor_plant: the emulated rigs, the plant nodes and the driver kit.

One home per rig (``trms/``, ``heli3dof/``: model, kernels, rig, node) and
what every rig shares (``plant_core``: sampling, faults, watchdog timing;
``plant_node``: the emulator's node on the driver kit's shell; ``shell_node``, the shell
every plant node, emulated or a real rig's driver, is built on; ``driver_kit``,
``connect_node``: what a driver author uses). The TRMS's UDP example (``udp_*``) sits here
for now (issue 21). Only modules with ``node`` in their name import ROS.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("rotor_plant")    # from package.xml, through setup.py
except PackageNotFoundError:                # run from a bare source tree
    __version__ = "unknown"
