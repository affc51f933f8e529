"""rotor_compose: the composition layer, one subpackage per application.

The only layer that puts plant, control and identification together; nothing below
imports it. Each application has its command line in its ``cli`` module:

- ``simulation``: the closed loops in one process (``engine``, ``trms_loop``,
  ``heli_loop`` and their compiled twins), any controller (``any_controller``), Monte
  Carlo, the Gymnasium environment; ``rotor_sim``.
- ``analysis``: operating points, linearisations, the example LQR's design;
  ``rotor_analysis``.
- ``calibration``: fitting the emulator's plant model to a rig's bags;
  ``rotor_calibrate``.
- ``bringup``: a rig's graph as separate processes, its monitor's rows, the scorecard,
  the UDP example pair; ``rig``, ``trms_udp_pair``.
- ``review``: a bag's review with a model's prediction, the papers' figures;
  ``bag_review``, ``make paper``.

``entry`` is every executable's launcher (setup.py reads its table). The conformance
check a driver author runs (``contract_check``) is in the driver kit, ``rotor_driver``.
"""
