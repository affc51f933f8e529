"""Build script: one ament_python package, ``rotor_plant``, shipping every ``rotor_*``
Python package (rotor_base, rotor_ros, rotor_driver, rotor_plant, rotor_control, rotor_ident,
rotor_bag, rotor_compose, and their subpackages) and every executable, so that
``ros2 run rotor_plant <exe>`` finds them all."""

import re
import runpy
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "rotor_plant"
# The version is written once, in package.xml (where ROS tools read it); the package
# metadata (importlib.metadata, rotor_plant.__version__, recorded bags) takes it from here.
VERSION = re.search(r"<version>([^<]+)</version>",
                    (Path(__file__).parent / "package.xml").read_text()).group(1)

# Every executable, and which need ROS 2, in one table the package also uses at run time
# (rotor_compose/entry.py, which imports only the standard library: read by path here).
ENTRY = runpy.run_path(str(Path(__file__).parent / "rotor_compose" / "entry.py"))

# What each offline tool imports beyond the core (issue 26; README, "Without ROS").
# requirements.txt stays the full development set, ROS 2 wheels included.
BAGS = ["mcap", "zstandard", "lz4", "rosbags"]
EXTRAS = {
    "review": [*BAGS, "matplotlib"],            # bag_review (--plot), bag_repair, paper plots
    "analysis": ["control", "matplotlib"],      # rotor_analysis
    # rotor_calibrate: its fits simulate the model thousands of times; the kernels as
    # plain Python take minutes where numba's take seconds (an 8 s bag: over 300 s).
    "calibration": [*BAGS, "numba"],
    "jit": ["numba"],                           # compiled kernels (optional, faster)
    "dask": ["distributed"],                    # rotor_sim --dask
    "gym": ["gymnasium"],                       # rotor_compose.simulation.gym_env
}
EXTRAS["offline"] = sorted({p for k in ("review", "analysis", "calibration") for p in EXTRAS[k]})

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
    # rotor_sim's closed loops and Monte Carlo (its progress bar: tqdm) need no more.
    install_requires=["setuptools", "numpy", "scipy", "pyyaml", "tqdm"],
    extras_require=EXTRAS,
    zip_safe=True,
    maintainer="rotor-rig developers",
    maintainer_email="rotor-rig@example.org",
    description="ROS 2 emulator of the TRMS and Quanser 3-DOF helicopter rigs",
    license="Apache-2.0",
    entry_points={"console_scripts": ENTRY["console_scripts"]()},
)
