"""rotor_driver: the driver kit, what a real rig's driver imports (docs/drivers.md).

- ``kit``: the ROS-free part, the ``Hardware`` protocol a driver implements, the command
  guard and the watchdog.
- ``shell_node``: ``PlantShell``, the node that puts a ``Hardware`` on the contract's
  topics (the emulator's plant node is built on it too).
- ``connect_node``: waiting for the controller before the first sample.
- ``conformance`` and ``contract_check_node``: ``contract_check``, the check a live back
  end must pass.

Nothing emulator-specific is here; the TRMS's UDP example driver is in
``rotor_plant.trms.udp``.
"""
