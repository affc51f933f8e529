"""The toy's registry entries (entry points of rotor_rig.rigs and rotor_rig.laws)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from rotor_base.registry import LawEntry, RigEntry
from toy_rig.rig import TOY

HERE = Path(__file__).resolve().parent
RIG = RigEntry("toy", TOY, "toy_rig.rig:PLANT", "toy_rig.node", str(HERE / "toy.yaml"),
               (4096,), (0.2,), str(HERE / "toy_scenarios.yaml"), "hold", ("toy_pd",),
               law_node="toy_rig.law_node")
LAW = LawEntry("toy_pd", "toy", "toy_rig.law:ToyPd")
#: The toy under a built-in rig's name: a registry must refuse it (test_registry).
TWIN = dataclasses.replace(RIG, name="trms")
