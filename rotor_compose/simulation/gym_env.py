"""The emulated rigs as Gymnasium environments: one step is one sample (issue 22, point 5).

    from rotor_compose.simulation.gym_env import HeliEnv, TrmsEnv
    env = TrmsEnv("pitch_disturbance")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

The plant is :func:`rotor_compose.simulation.any_controller.simulate`'s: the nodes' plant
core around the emulated rig, in the lock-step order, through a scenario of
``config/<rig>_scenarios.yaml`` and a seed (the sensor noise). The observation is
:class:`rotor_base.policy.Observer`'s of each sample; the action is the command [V],
handed to the plant as ``motor_voltage`` is (beyond the limits: clamped and counted in
``info``). The reward is minus the squared errors [rad^2] after the step, less
``effort_weight`` times the squared command [V^2]. An episode ends (``truncated``) at the
scenario's duration; it never terminates otherwise: the rigs' stops hold them.

- ``TrmsEnv``: observes pitch and yaw from hover [rad] and the main and tail rotor speeds
  [rad/s]; the errors are pitch and yaw from hover; the action is (main, tail).
- ``HeliEnv``: observes elevation, pitch and travel [rad] and the scenario's reference
  model outputs, elevation and travel [rad] (the paper's reference of config/mfc.yaml
  unless another is given, started at rest at the first sample); the errors are the
  reference minus elevation and travel; the action is (front, back).

A policy trained here runs unchanged as a controller: ``rotor_base.policy.
policy_controller(policy)`` (``simulate``, ``rotor_sim --controller``, ``rig
--controller``), and over the same scenario and seed it gives this environment's
trajectory to the bit (``test/test_gym_env.py``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from rotor_base import contract
from rotor_base.errors import ConfigError
from rotor_base.paramspec import load_ros_params
from rotor_base.policy import Observer
from rotor_base.protocols import ControllerContext, as_sample
from rotor_base.reference_model import ReferenceParams
from rotor_base.resources import default_config
from rotor_base.scenarios import Scenario
from rotor_base.stamps import stamp_ns, stamp_seconds
from rotor_compose.simulation import heli_loop, trms_loop
from rotor_compose.simulation.engine import emulated_plant
from rotor_plant.heli3dof.rig import HeliReading, HeliRig
from rotor_plant.trms.rig import TrmsReading, TrmsRig

Obs = NDArray[np.float64]


class _RigEnv(gymnasium.Env[Obs, Obs]):
    """A rig through one scenario, a sample per step (:class:`TrmsEnv`, :class:`HeliEnv`).

    Parameters
    ----------
    rig : str
    scenario : str
        A scenario of ``config/<rig>_scenarios.yaml``.
    duration : float, optional
        Overrides the scenario's duration [s] (the episode's length).
    plant_params : path or mapping, optional
        The plant's parameter file (or flat parameters), default ``config/<rig>.yaml``.
    effort_weight : float
        Weight of the squared command in the reward [rad^2 / V^2], >= 0.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's protocol)

    def __init__(self, rig: str, scenario: str, duration: float | None,
                 plant_params: str | Path | Mapping[str, Any] | None,
                 effort_weight: float) -> None:
        from rotor_compose.simulation.cli import scenario_for

        if not effort_weight >= 0.0:
            raise ConfigError(f"effort_weight {effort_weight!r}: expected a number >= 0")
        self.rig_name = rig
        self.scenario: Scenario = scenario_for(rig, scenario, duration)
        self.plant_flat = (dict(plant_params) if isinstance(plant_params, Mapping) else
                           load_ros_params(plant_params or default_config(f"{rig}.yaml"),
                                           f"{rig}_node"))
        self.effort_weight = float(effort_weight)
        self._build(0)
        limits = np.array(self._rig.voltage_limits, dtype=float)
        self.action_space = spaces.Box(limits[:, 0], limits[:, 1], dtype=np.float64)
        n_obs = len(self._observe(self._probe()))
        self._build(0)
        self.observation_space = spaces.Box(-np.inf, np.inf, (n_obs,), dtype=np.float64)

    def _plant_and_context(self, seed: int) -> tuple[Any, Any, Any, ControllerContext]:
        """The rig's plant setup, emulated rig, plant core and controller context."""
        raise NotImplementedError

    def _errors(self, obs: Obs) -> Obs:
        """What the reward squares, from an observation [rad]."""
        raise NotImplementedError

    def _build(self, seed: int) -> None:
        self._plant, self._rig, self._core, self.context = self._plant_and_context(seed)
        self._observe = Observer(self.context)
        self._pending: list[tuple[float, Any]] = []
        self._t = 0.0

    def _probe(self) -> Any:
        """A first sample (for the observation's size)."""
        self._core.take_sample(self._on_sample)
        t, reading = self._pending.pop()
        return as_sample(t, reading)

    def _on_sample(self, t: float) -> None:
        # Stamped and read as run_lockstep does, so that the trajectory is simulate()'s.
        self._pending.append((stamp_seconds(stamp_ns(t)), self._core.sense(self._rig.read())))

    def _next(self) -> tuple[Obs | None, bool]:
        """The next sample the plant delivers (a dropped one gets no answer, as in the
        lock-step order), and whether the run ended."""
        while True:
            if not self._pending:        # the last step ended the run without a sample
                return None, True
            t, reading = self._pending.pop()
            if reading is not None:
                self._t = t
                return self._observe(as_sample(t, reading)), self._core.finished
            if self._core.finished:
                return None, True
            self._core.step_sample(self._on_sample)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[Obs, dict[str, Any]]:
        """Start the scenario again; ``seed`` seeds the sensor noise (drawn from the
        environment's generator when None)."""
        super().reset(seed=seed)
        del options
        plant_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        self._build(plant_seed)
        self._core.take_sample(self._on_sample)
        obs, _ = self._next()
        if obs is None:
            raise RuntimeError("the scenario delivered no sample")
        self._last = obs
        return obs, {"t": self._t, "seed": plant_seed}

    def step(self, action: Obs) -> tuple[Obs, float, bool, bool, dict[str, Any]]:
        """Answer the current sample with ``action`` [V]; integrate to the next sample.

        Raises
        ------
        RuntimeError
            The episode has ended (``truncated`` was returned): call :meth:`reset`.
        """
        if self._core.finished:
            raise RuntimeError("the episode has ended (truncated at the scenario's "
                               "duration): call reset()")
        volts = [float(v) for v in np.asarray(action, dtype=float).ravel()]
        verdict = self._core.command(volts)
        self._core.step_sample(self._on_sample)
        # The sample the step ends on; at the run's end it gets no answer (as in the
        # lock-step order) and the episode is truncated.
        obs, ended = self._next()
        if obs is None:             # the run ended on a dropped sample: the last one seen
            obs = self._last
        self._last = obs
        held = np.asarray(self._rig.voltage, dtype=float)
        reward = (-float(np.sum(self._errors(obs) ** 2))
                  - self.effort_weight * float(np.sum(held**2)))
        c = self._core.counters
        info = {"t": self._t, "command": verdict, "voltage": tuple(float(v) for v in held),
                "rejected_length": c.rejected_length, "rejected_nonfinite": c.rejected_nonfinite,
                "watchdog_trips": c.watchdog_trips}
        return obs, reward, False, ended, info


class TrmsEnv(_RigEnv):
    """The TRMS through one scenario, a sample per step (the module's docstring).

    Parameters
    ----------
    scenario : str
        A scenario of ``config/trms_scenarios.yaml`` (default ``pitch_disturbance``).
    duration, plant_params, effort_weight
        As for :class:`_RigEnv`.
    """

    def __init__(self, scenario: str = "pitch_disturbance", duration: float | None = None,
                 plant_params: str | Path | Mapping[str, Any] | None = None,
                 effort_weight: float = 0.0) -> None:
        super().__init__("trms", scenario, duration, plant_params, effort_weight)

    def _plant_and_context(self, seed: int) -> tuple[Any, Any, Any, ControllerContext]:
        plant = trms_loop.setup_plant(self.plant_flat, self.scenario, seed)
        rig, core = emulated_plant(plant, TrmsRig, TrmsReading)
        return plant, rig, core, ControllerContext(
            "trms", contract.TRMS, 1.0 / plant.node.sensor_rate, tuple(rig.voltage_limits),
            plant.encoder_zero, self.scenario, seed)

    def _errors(self, obs: Obs) -> Obs:
        return obs[:len(contract.TRMS.encoder_joints)]       # pitch and yaw from hover


class HeliEnv(_RigEnv):
    """The 3-DOF helicopter through one scenario, a sample per step, tracking the
    scenario's reference (the module's docstring).

    Parameters
    ----------
    scenario : str
        A scenario of ``config/heli3dof_scenarios.yaml`` (default ``nominal``).
    duration, plant_params, effort_weight
        As for :class:`_RigEnv`.
    reference : ReferenceParams, optional
        The reference to track (default the paper's, ``reference`` of config/mfc.yaml).
    """

    def __init__(self, scenario: str = "nominal", duration: float | None = None,
                 plant_params: str | Path | Mapping[str, Any] | None = None,
                 effort_weight: float = 0.0, reference: ReferenceParams | None = None
                 ) -> None:
        from rotor_compose.simulation.any_controller import paper_reference

        self.reference = reference if reference is not None else paper_reference()
        super().__init__("heli3dof", scenario, duration, plant_params, effort_weight)

    def _plant_and_context(self, seed: int) -> tuple[Any, Any, Any, ControllerContext]:
        # As simulate() builds the helicopter's run (any_controller.simulate_heli).
        plant = heli_loop.setup_plant(self.plant_flat, self.scenario, seed)
        rig, core = emulated_plant(plant, HeliRig, HeliReading)
        return plant, rig, core, ControllerContext(
            "heli3dof", contract.HELI3DOF, 1.0 / plant.node.sensor_rate,
            tuple(rig.voltage_limits), (0.0, 0.0, 0.0), self.scenario, seed, self.reference)

    def _errors(self, obs: Obs) -> Obs:
        # (elevation_ref, travel_ref) minus (elevation, travel).
        return obs[3:5] - obs[[0, 2]]

