"""Real-time fidelity: the plant's sample timing and the controller's latency over DDS.

    python benchmarks/realtime.py [--duration 60] [--realtime-priority 50] [--json]

Plant (1 kHz integration, 500 Hz sensors) and TSMC controller run as separate
processes in real time, holding hover, at the nodes' default
``realtime_priority`` (SCHED_FIFO 50 where permitted; 0 for normal
scheduling); this process listens with the standard executor, which passes
each message's DDS source timestamp. Lateness of a sample = the publish time
of the later of its two messages (encoders, tachometers) minus its scheduled
time (its stamp, t0 + k Ts); latency through the controller = publish time of
the controller's ``tsmc_state`` for the sample minus that (``tsmc_state`` is
published right after ``motor_voltage``, so this bounds the sensor-to-command
latency from above).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import time

import numpy as np
import rclpy
from common import ROOT, cpu_seconds, emit
from diagnostic_msgs.msg import DiagnosticArray
from lockstep import _env
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from rotor_compose.bringup.graph_run import node_command


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--realtime-priority", type=int, default=50,
                    help="SCHED_FIFO priority of plant and controller (0: normal scheduling)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    prio = {"realtime_priority": args.realtime_priority}
    domain = 200 + os.getpid() % 30
    env = _env(domain)
    cfg = ROOT / "config"
    os.environ.update(env)           # this probe joins the graph the same way
    rclpy.init(domain_id=domain)
    node = rclpy.create_node("rt_probe")
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    enc: dict[int, int] = {}
    tach: dict[int, int] = {}
    state: dict[int, int] = {}
    diag: dict[str, str] = {}

    def keep(into: dict[int, int]):
        def cb(msg: JointState, info: dict) -> None:
            into[msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec] = \
                int(info["source_timestamp"])
        return cb

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.endswith(": plant"):
                diag.update({kv.key: kv.value for kv in st.values})

    node.create_subscription(JointState, "/trms/encoders", keep(enc), qos)
    node.create_subscription(JointState, "/trms/tsmc_state", keep(state), qos)
    # The plant waits until awaited observers subscribe each of its sample topics.
    node.create_subscription(JointState, "/trms/tachometers", keep(tach), qos)
    node.create_subscription(DiagnosticArray, "/trms/diagnostics", on_diag, qos)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ctrl = subprocess.Popen(node_command("rotor_control.tsmc.node", cfg / "tsmc.yaml",
                                         {"pitch_offset": 0.0, **prio}), env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    plant = subprocess.Popen(node_command(
        "rotor_plant.trms.node", cfg / "trms.yaml",
        {"stop_after": args.duration + 10.0, "initial.at_rest": False,
         "initial.rotors_at_hover": True, "wait_for_controller": True,
         "await_subscribers": "/rt_probe", **prio}), env=env, stdout=subprocess.DEVNULL,
        stderr=subprocess.STDOUT)
    # Skip the first 2 s (start-up), then measure for the duration.
    while len(enc) < 1000 and plant.poll() is None:
        ex.spin_once(timeout_sec=0.05)
    c0 = {"plant": cpu_seconds(plant.pid), "controller": cpu_seconds(ctrl.pid)}
    start_stamp = max(enc)
    t0 = time.monotonic()
    while plant.poll() is None and time.monotonic() - t0 < args.duration:
        ex.spin_once(timeout_sec=0.05)
    wall = time.monotonic() - t0
    c1 = {"plant": cpu_seconds(plant.pid), "controller": cpu_seconds(ctrl.pid)}
    for _ in range(20):
        ex.spin_once(timeout_sec=0.05)
    for p in (plant, ctrl):
        p.terminate()
        p.wait(30)
    stamps = np.array(sorted(s for s in enc if s > start_stamp))
    stamps = stamps[:-100]              # the last ones may still be on their way
    # A sample is complete when both its messages are out; the controller can
    # answer only then.
    done = {s: max(enc[s], tach.get(s, enc[s])) for s in stamps}
    late = np.array([done[s] - s for s in stamps]) * 1e-9
    lat = np.array([state[s] - done[s] for s in stamps if s in state]) * 1e-9
    span = (stamps[-1] - stamps[0]) * 1e-9
    rows = [
        {"figure": "scheduling of plant and controller (diagnostics)",
         "value": diag.get("scheduling", "?")},
        {"figure": "measured span of rig time (s)", "value": f"{span:.1f}"},
        {"figure": "sensor samples received / expected at 500 Hz",
         "value": f"{len(stamps)} / {round(span * 500) + 1}"},
        {"figure": "plant: missed samples (whole run, diagnostics)",
         "value": diag.get("missed_samples", "?")},
        {"figure": "samples published within 0.5 ms of schedule",
         "value": f"{100 * np.mean(late <= 0.5e-3):.2f} %", "goal": ">= 99.9 %"},
        {"figure": "sample lateness p50 / p99 / max (ms)",
         "value": f"{1e3 * np.percentile(late, 50):.3f} / {1e3 * np.percentile(late, 99):.3f}"
                  f" / {1e3 * late.max():.2f}"},
        {"figure": "sensor-to-command latency p50 / p99 (ms)",
         "value": f"{1e3 * np.percentile(lat, 50):.3f} / {1e3 * np.percentile(lat, 99):.3f}",
         "goal": "p99 <= 1 ms", "p99": float(np.percentile(lat, 99))},
    ]
    for name in ("plant", "controller"):
        rows.append({"figure": f"CPU share of the {name} process (of one core)",
                     "value": f"{100 * (c1[name] - c0[name]) / wall:.0f} %"})
    node.destroy_node()
    rclpy.shutdown()
    emit(f"real-time mode over DDS ({args.duration:g} s, TRMS + TSMC)", rows, args.json)


if __name__ == "__main__":
    main()
