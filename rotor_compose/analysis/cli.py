"""``rotor_analysis``: operating point and linear analysis of a rig model.

    rotor_analysis trms [--params-file config/trms.yaml] [--json | --tsmc-config]
    rotor_analysis heli3dof [--params-file F] [--json | --mfc-config | --rls-config]

Everything printed is computed from the model code and the parameter file. TRMS: the
hover point (rotor speeds, torques and the motor voltages that hold it), the rest pitch,
the linearisation (3) about hover with the motor torques as inputs, its eigenvalues, the
controllability rank and the zero-dynamics eigenvalues of the outputs (pitch, yaw), plus
the terminal sliding mode design computed from that linearisation (``trms``). The
helicopter: p1..p10 of model (1), the hover voltage and the rest elevation (``heli``).
Each rig's analysis is its registry entry's ``analysis`` (``rotor_base/registry.py``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from rotor_base import registry
from rotor_base.errors import ConfigError, ModelError


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``rotor_analysis``."""
    ap = argparse.ArgumentParser(prog="rotor_analysis", description=__doc__.split("\n\n")[0])
    ap.add_argument("rig", choices=registry.rig_choices(ap.error, "analysis"),
                    help="which rig model to analyse")
    ap.add_argument("--params-file", help="ROS parameter YAML (default: config/<rig>.yaml)")
    out = ap.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print one JSON object")
    out.add_argument("--tsmc-config", action="store_true",
                     help="trms: print the tsmc_node parameter file (config/tsmc.yaml)")
    ap.add_argument("--paper", action="store_true", help="with --tsmc-config / --mfc-config: "
                    "the paper's law and rate filter exactly (config/*_paper.yaml)")
    out.add_argument("--lqr-config", action="store_true",
                     help="print the example LQR's parameter file, designed in volts "
                     "(examples/trms_lqr.yaml, examples/heli_lqr.yaml; "
                     "rotor_compose.analysis.lqr_design)")
    out.add_argument("--mfc-config", action="store_true",
                     help="heli3dof: print the mfc_node parameter file (config/mfc.yaml)")
    out.add_argument("--rls-config", action="store_true",
                     help="heli3dof: print the rls_node parameter file (config/rls.yaml)")
    args = ap.parse_args(argv)
    if args.paper and not (args.tsmc_config or args.mfc_config):
        ap.error("--paper goes with --tsmc-config or --mfc-config")
    try:
        text = registry.served(args.rig, "analysis", "rotor_analysis")(args)
    except (ConfigError, ModelError) as err:
        sys.stderr.write(f"rotor_analysis: {err}\n")
        sys.exit(2)
    sys.stdout.write(text)


if __name__ == "__main__":
    main()
