"""A rig's graph as separate processes over DDS (``rig``, :mod:`.cli`).

``graph_run`` starts the processes in order and watches them from the monitor
(:mod:`rotor_ros.monitor_node`); ``rig_user`` puts a user's controller in the graph;
``scorecard`` runs every controller through the standard scenarios; ``recording_check``
says whether a bag holds every sample; ``udp_pair`` starts the TRMS's UDP example
(``trms_udp_pair``).
"""
