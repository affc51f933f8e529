"""The helicopter's example LQR as a plain rclpy node, written from docs/contract.md alone
(no kit): the helicopter's twin of ``examples/trms_lqr_node.py``.

    PYTHONPATH=. python examples/heli_lqr_node.py --ros-args \
        --params-file config/mfc.yaml -r __node:=mfc_node    # its reference.* section
    PYTHONPATH=. rig heli3dof --controller "python examples/heli_lqr_node.py" --mode lockstep

What any node needs to be a controller of the helicopter: subscribe ``encoders``
(RELIABLE, VOLATILE: the plant starts once the node that publishes ``motor_voltage``
subscribes them; the rig has no tachometers), answer each sample once with
``motor_voltage`` (``data = [front, back]`` in V), and track the scenario's reference:
``rig heli3dof --controller`` hands it over as the parameters ``reference.*`` (the names
of ``config/mfc.yaml``'s ``reference`` section), which this node declares with the
paper's values as defaults. ``examples/heli_lqr.py`` is the same law on the controller
kit (``heli_law_node``); this is the long way, for a node that cannot use the kit.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from examples.heli_lqr import HeliLqr
from rotor_base import contract
from rotor_base.protocols import ControllerContext, Sample
from rotor_base.reference_model import ReferenceParams, SquareWave

WAVE = ("initial", "start", "half_period", "first", "second")


class HeliLqrNode(Node):
    """Answers each encoder sample with the LQR's command."""

    def __init__(self) -> None:
        super().__init__("lqr_node", namespace="/heli3dof")
        ts = float(self.declare_parameter("sample_period", 0.002).value)
        paper = ReferenceParams()

        def number(name: str, default: float) -> float:
            return float(self.declare_parameter(f"reference.{name}", default).value)

        def poles(name: str, default: tuple[float, ...]) -> tuple[float, ...]:
            value = self.declare_parameter(f"reference.{name}", list(default)).value
            return tuple(float(v) for v in value)

        reference = ReferenceParams(
            poles_elevation=poles("poles_elevation", paper.poles_elevation),
            poles_travel=poles("poles_travel", paper.poles_travel),
            elevation=SquareWave(**{k: number(f"elevation.{k}", getattr(paper.elevation, k))
                                    for k in WAVE}),
            travel=SquareWave(**{k: number(f"travel.{k}", getattr(paper.travel, k))
                                 for k in WAVE}))
        ctx = ControllerContext("heli3dof", contract.HELI3DOF, ts,
                                contract.HELI3DOF.voltage_limits, (0.0, 0.0, 0.0),
                                reference=reference)
        self.law = HeliLqr(ctx)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(Float64MultiArray, "motor_voltage", qos)
        self.create_subscription(JointState, "encoders", self.on_encoders, qos)

    def on_encoders(self, msg: JointState) -> None:
        """One sample, one answer."""
        names = list(msg.name)
        angles = tuple(msg.position[names.index(j)] for j in contract.HELI3DOF.encoder_joints)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        out = self.law.command_for(Sample(t, angles))
        self.pub.publish(Float64MultiArray(data=list(out.voltage)))


def main() -> None:
    """Init, spin, clean exit on Ctrl-C or shutdown (the rclpy pattern)."""
    rclpy.init(args=sys.argv)
    node = HeliLqrNode()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
