"""Operating points and linear analysis of the rig models (``rotor_analysis``).

``trms`` (the TRMS's, and the command line), ``heli`` (the helicopter's) and
``lqr_design`` (the example LQR controllers, designed in volts).
"""
