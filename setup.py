"""Build script: one ament_python package, ``rotor_plant``, shipping three Python
packages (rotor_plant, rotor_control, rotor_ident) and every executable, so that
``ros2 run rotor_plant <exe>`` finds them all."""

from glob import glob

from setuptools import setup

PACKAGE = "rotor_plant"

NODES = {
    "trms_node": "rotor_plant.trms_node:main",
    "tsmc_node": "rotor_control.tsmc_node:main",
    "heli3dof_node": "rotor_plant.heli3dof_node:main",
    "mfc_node": "rotor_control.mfc_node:main",
    "rls_node": "rotor_ident.rls_node:main",
    "mcap_recorder": "rotor_bag.recorder_node:main",
    "bag_replay": "rotor_bag.replay_node:main",
    "foxglove_bridge": "rotor_bag.foxglove_bridge:main",
}
TOOLS = {
    "rotor_analysis": "rotor_plant.analysis:main",
    "rotor_sim": "rotor_plant.sim:main",
    "rig": "rotor_plant.bringup:main",
    "bag_review": "rotor_bag.review:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=["rotor_plant", "rotor_control", "rotor_ident", "rotor_bag"],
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
