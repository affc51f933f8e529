"""Fitting the emulator's plant model to a rig's recorded runs (``rotor_calibrate``,
:mod:`.cli`).

``data`` reads what a calibration may use from a bag; ``fit`` is the least-squares
machinery both rigs share; ``trms`` and ``heli`` are each rig's fit; ``report`` the
report; ``param_file`` writes the calibrated parameter file; ``check`` measures how well
a calibrated emulator predicts (benchmarks/calibration*.py).
"""
