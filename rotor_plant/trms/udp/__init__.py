"""The TRMS's example driver over UDP (docs/drivers.md): ``frames`` (the wire format),
``link`` (the driver's side), ``firmware`` (a fake rig on the emulator),
``driver_node`` (``trms_udp_driver``) and their errors (``errors``)."""
