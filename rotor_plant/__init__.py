"""rotor_plant: models and plant nodes of the emulated rotor rigs.

The subpackages without ``node`` in their name import no ROS code: they are the
pure cores (physics, sensors, integration) that the nodes, the offline
simulator and the tests share.
"""

__version__ = "0.1.0"
