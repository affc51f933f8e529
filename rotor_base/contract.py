"""The topic contract between a plant (emulator, bag replay, real-rig driver)
and the controllers: names, joint order, units. Documented in docs/contract.md.

Plain data, no ROS import: the nodes, the tests and the review tools read the
same definitions, so they cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

TOPIC_ENCODERS = "encoders"
TOPIC_TACHOMETERS = "tachometers"
TOPIC_MOTOR_VOLTAGE = "motor_voltage"
TOPIC_DIAGNOSTICS = "diagnostics"

# Depth of every contract topic's history. All contract topics are RELIABLE,
# KEEP_LAST, VOLATILE: lock-step depends on no sample being dropped, and a
# best-effort subscriber (a viewer) still matches a reliable publisher.
QOS_DEPTH = 10
# History of the nodes' publishers: a reliable writer keeps this many samples for
# repair, so that a reader starved of CPU for a while (the recorder while a node
# starts up on a loaded machine) is repaired instead of losing samples. 2 s at
# 500 Hz: a recorder frozen 2.5 s lost 258 samples, one starved at load 19 on two
# cores lost samples up to 7 s back. (5000 was tried: a restarted plant's first
# samples then missed the recorder in 4 of 8 runs of test_killing_and_restarting_nodes,
# not understood; left for later.) Readers keep QOS_DEPTH: a controller must not work
# through stale samples.
PUBLISHER_DEPTH = 1000


@dataclass(frozen=True)
class RigContract:
    """What one rig's plant offers and takes.

    Attributes
    ----------
    namespace : str
        Default namespace of the rig's nodes and topics.
    encoder_joints : tuple of str
        ``JointState.name`` of ``encoders``; ``position`` in rad, in this order.
    tacho_joints : tuple of str
        ``JointState.name`` of ``tachometers``; ``velocity`` in rad/s (empty: none).
    command_names : tuple of str
        Meaning of ``motor_voltage`` ``data`` entries, volts, in this order.
    sample_period : float
        The nominal time between two samples [s] (the plant's ``sensor_rate`` may differ:
        a run tells its controller the plant's own).
    voltage_limits : tuple of (float, float)
        Per command entry, the range the contract states [V] (the plant clamps beyond).
    watchdog_timeout : float
        The plant turns the motors off this long after its last valid command [s] (the
        emulator's ``command_timeout``; a real rig's driver states its own).
    free_joints : tuple of str
        Encoder joints that turn freely (the helicopter's travel): no bound on the angle.
        Every other joint reads within 2 pi rad.
    rest_pose : tuple of (str, float)
        Joints whose reading the contract fixes with the motors off and the rig at rest
        [rad] (the helicopter's elevation on its stop): offset by whole counts so that
        the quantised reading is the nearest count to it.
    """

    namespace: str
    encoder_joints: tuple[str, ...]
    tacho_joints: tuple[str, ...]
    command_names: tuple[str, ...]
    sample_period: float
    voltage_limits: tuple[tuple[float, float], ...]
    watchdog_timeout: float = 0.1
    free_joints: tuple[str, ...] = ()
    rest_pose: tuple[tuple[str, float], ...] = ()


def at_limit(volts: ArrayLike, limits: tuple[tuple[float, float], ...]) -> NDArray[np.bool_]:
    """Whether a command is saturated by the contract's rule: an entry at or beyond its
    limit, whoever clipped it (the rule of ``simulate``, ``rig --controller``, the
    scorecard and ``bag_review``, which see only the contract's topics).

    Parameters
    ----------
    volts : array_like, shape (n,) or (k, n)
        One command, or one per row [V].
    limits : tuple of (float, float), n of them
        Per entry, the lowest and highest voltage [V] (``RigContract.voltage_limits``).

    Returns
    -------
    ndarray of bool, shape () or (k,)
    """
    v = np.asarray(volts, dtype=float)
    lo, hi = np.array(limits, dtype=float).T
    return np.any((v <= lo) | (v >= hi), axis=-1)


TRMS = RigContract("/trms", ("pitch", "yaw"), ("main_rotor", "tail_rotor"), ("main", "tail"),
                   0.002, ((-2.5, 2.5), (-2.5, 2.5)))
HELI3DOF = RigContract("/heli3dof", ("elevation", "pitch", "travel"), (), ("front", "back"),
                       0.002, ((0.0, 5.0), (0.0, 5.0)), free_joints=("travel",),
                       rest_pose=(("elevation", -0.336),))

# Topic of the TRMS controller (beyond the plant contract): sensor_msgs/JointState used as
# stamped named values in ``position``, stamped with the sample it answers.
TOPIC_TSMC_STATE = "tsmc_state"
TSMC_STATE_NAMES = ("s1", "s1_dot", "s1_ddot", "s2", "s2_dot", "s2_ddot", "tau_main",
                    "tau_tail", "voltage_main", "voltage_tail", "saturated", "status")

# Topics of the helicopter's controller and identifier (beyond the plant contract).
# Both are sensor_msgs/JointState used as stamped named values in ``position``.
TOPIC_MFC_STATE = "mfc_state"
MFC_STATE_NAMES = ("e1", "e1_dot", "e2", "e2_dot", "elevation_ref", "travel_ref", "u_m1",
                   "u_m2", "u1", "u2", "voltage_front", "voltage_back", "elevation_rate",
                   "pitch_rate", "travel_rate", "saturated", "cos_guard", "thrust_guard",
                   "status", "model_updates")
TOPIC_RLS_ESTIMATES = "rls_estimates"
# The helicopter scenario's reference signals, published by the graph's reference_node
# (rotor_control.reference_node) for any controller: sensor_msgs/JointState stamped with
# the encoder sample it belongs to, ``position`` the reference model's outputs and
# ``velocity`` their rates, for the joints REFERENCE_JOINTS.
TOPIC_REFERENCE = "reference"
REFERENCE_JOINTS = ("elevation", "travel")
RLS_ESTIMATE_NAMES = (*(f"p{i}" for i in range(1, 14)), "trace_elevation", "trace_pitch",
                      "trace_travel", "lambda", "updates")
# Numeric ``status`` of the controllers' state topics.
STATUS_CODES = {"ok": 0.0, "hold": 1.0, "safe": 2.0}

# The type of each topic of the contract and of the controllers' topics, by the name
# under a rig's namespace; the lock-step clock is ``/clock``. A reader of a bag checks a
# topic's type against these before it reads its fields.
TOPIC_TYPES = {TOPIC_ENCODERS: "sensor_msgs/msg/JointState",
               TOPIC_TACHOMETERS: "sensor_msgs/msg/JointState",
               TOPIC_MOTOR_VOLTAGE: "std_msgs/msg/Float64MultiArray",
               TOPIC_DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
               TOPIC_TSMC_STATE: "sensor_msgs/msg/JointState",
               TOPIC_MFC_STATE: "sensor_msgs/msg/JointState",
               TOPIC_RLS_ESTIMATES: "sensor_msgs/msg/JointState",
               TOPIC_REFERENCE: "sensor_msgs/msg/JointState"}
TOPIC_CLOCK = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"


def topic_type(topic: str) -> str | None:
    """The type the contract gives ``topic`` (``/trms/encoders``, ``/clock``), ``None`` for
    a topic that is not the contract's."""
    if topic == TOPIC_CLOCK:
        return CLOCK_TYPE
    ns, _, name = topic.rpartition("/")
    if ns in (TRMS.namespace, HELI3DOF.namespace):
        return TOPIC_TYPES.get(name)
    return None
