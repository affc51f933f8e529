"""rotor_plant: the emulated rigs and their plant nodes.

One home per rig (``trms/``, ``heli3dof/``: model, kernels, rig, node; the TRMS's UDP
example driver in ``trms/udp/``) and what every emulated rig shares (``plant_core``:
sampling, faults, watchdog timing; ``emulated``: the emulator as the driver kit's
``Hardware``; ``plant_node``: the emulator's node on the kit's shell). The driver kit
itself is ``rotor_driver``. Only modules with ``node`` in their name import ROS.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("rotor_plant")    # from package.xml, through setup.py
except PackageNotFoundError:                # run from a bare source tree
    __version__ = "unknown"
