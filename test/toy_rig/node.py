"""``toy_node``: the toy rig's plant node, the project's plant node around it."""

from __future__ import annotations

import sys

from rotor_plant.plant_node import PlantNode
from rotor_ros.runner import run_node
from toy_rig.rig import PLANT

if __name__ == "__main__":
    sys.exit(run_node(lambda: PlantNode(PLANT), None))
