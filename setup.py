"""Build script: one ament_python package, ``rotor_plant``, shipping every ``rotor_*``
Python package (rotor_base, rotor_ros, rotor_plant, rotor_control, rotor_ident, rotor_bag,
rotor_compose, and their subpackages) and every executable, so that ``ros2 run rotor_plant
<exe>`` finds them all."""

import re
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "rotor_plant"
# The version is written once, in package.xml (where ROS tools read it); the package
# metadata (importlib.metadata, rotor_plant.__version__, recorded bags) takes it from here.
VERSION = re.search(r"<version>([^<]+)</version>",
                    (Path(__file__).parent / "package.xml").read_text()).group(1)

NODES = {
    "trms_node": "rotor_plant.trms.node:main",
    "tsmc_node": "rotor_control.tsmc.node:main",
    "law_node": "rotor_control.law_node:main",
    "heli3dof_node": "rotor_plant.heli3dof.node:main",
    "mfc_node": "rotor_control.mfc.node:main",
    "rls_node": "rotor_ident.rls_node:main",
    "mcap_recorder": "rotor_bag.recorder_node:main",
    "bag_replay": "rotor_bag.replay_node:main",
    "foxglove_bridge": "rotor_bag.foxglove_node:main",
    "trms_udp_driver": "rotor_plant.udp_driver_node:main",
}
TOOLS = {
    "rotor_analysis": "rotor_compose.analysis:main",
    "rotor_sim": "rotor_compose.sim:main",
    "rig": "rotor_compose.rig:main",
    "bag_review": "rotor_compose.review_fit:main",
    "contract_check": "rotor_compose.contract_check_node:main",
    "rotor_calibrate": "rotor_compose.calibrate:main",
    "bag_repair": "rotor_bag.repair:main",
    "trms_udp_firmware": "rotor_plant.udp_firmware:main",
    "trms_udp_pair": "rotor_compose.udp_pair:main",
}

setup(
    name=PACKAGE,
    version=VERSION,
    packages=find_packages(include=["rotor_*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")
         + glob("config/*.json")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools", "numpy", "scipy", "pyyaml"],
    zip_safe=True,
    maintainer="rotor-rig developers",
    maintainer_email="rotor-rig@example.org",
    description="ROS 2 emulator of the TRMS and Quanser 3-DOF helicopter rigs",
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{k} = {v}" for k, v in {**NODES, **TOOLS}.items()]},
)
