"""Closed loops in one process, without ROS (``rotor_sim``, :mod:`.cli`).

``engine`` runs the lock-step order of an offline loop; ``trms_loop`` and ``heli_loop``
are our two controllers' loops, ``trms_compiled`` and ``heli_compiled`` their numba twins;
``any_controller`` runs any object of the ``Controller`` protocol (``simulate``);
``montecarlo`` draws parameters per run; ``gym_env`` holds the rigs as Gymnasium
environments; ``heli_report`` formats helicopter runs.
"""
