"""A policy (observation in, volts out) as a controller: what a Gymnasium environment
trains is what the controller kit runs.

    from rotor_base.policy import policy_controller
    MyPolicy = policy_controller(lambda obs: model.predict(obs, deterministic=True)[0])

``MyPolicy`` is then a controller like any other: ``simulate(MyPolicy, "trms")``,
``rotor_sim trms --controller my_module:MyPolicy``, ``rig trms --controller
my_module:MyPolicy``. The observation is :class:`Observer`'s of each sample, the one the
environments of ``rotor_compose.simulation.gym_env`` observe with (``TrmsEnv``,
``HeliEnv``), so a policy trained there sees the same numbers on the rig
(docs/controllers.md, "Learning a controller").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from rotor_base.protocols import ControllerContext, Sample
from rotor_base.reference_model import TrackingReference

#: A policy: the observation (:class:`Observer`) to the command [V].
Policy = Callable[[NDArray[np.float64]], Sequence[float] | NDArray[np.float64]]


def observation(sample: Sample, context: ControllerContext) -> NDArray[np.float64]:
    """What a policy observes of one sample: the angles from the rig's zero [rad] (the
    reading plus the scenario's encoder offsets; TRMS: from hover), then the speeds
    [rad/s], in the contract's joint order. Shape ``(len(angles) + len(speeds),)``."""
    angles = np.asarray(sample.angles, dtype=float) + np.asarray(context.encoder_offsets,
                                                                 dtype=float)
    return np.concatenate([angles, np.asarray(sample.speeds, dtype=float)])


class Observer:
    """What a policy observes, sample by sample: :func:`observation`, and where the
    scenario has a reference to track (the helicopter's, ``context.reference``) the
    reference model's elevation and travel after it (built from the readings as the
    figures build it: :class:`rotor_base.reference_model.TrackingReference`). Shape
    ``(len(angles) + len(speeds) [+ 2],)``.

    Parameters
    ----------
    context : ControllerContext
    """

    def __init__(self, context: ControllerContext) -> None:
        self.context = context
        self.track: TrackingReference | None = None
        if context.reference is not None:
            joints = context.contract.encoder_joints
            self.track = TrackingReference(context.reference)
            self.tracked = (joints.index("elevation"), joints.index("travel"))

    def __call__(self, sample: Sample) -> NDArray[np.float64]:
        """The observation of the next sample (call once per sample, in order)."""
        obs = observation(sample, self.context)
        if self.track is None:
            return obs
        i, j = self.tracked
        ref = self.track.step(sample.t, sample.angles[i], sample.angles[j])
        return np.concatenate([obs, np.asarray(ref.outputs, dtype=float)])


class PolicyController:
    """A controller that asks ``policy`` for the command of each sample.

    Parameters
    ----------
    context : ControllerContext
        The rig's contract and the scenario's offsets.
    policy : callable
        Observation (:class:`Observer`) to volts; a sequence or array of one value per
        command entry. Its output is handed to the plant as it is (the plant clamps a
        command beyond the limits and counts it, as for any controller).
    """

    def __init__(self, context: ControllerContext, policy: Policy) -> None:
        self.context = context
        self.policy = policy
        self.observe = Observer(context)

    def command_for(self, sample: Sample) -> tuple[float, ...]:
        """The policy's command for ``sample`` [V]."""
        action = np.asarray(self.policy(self.observe(sample)), dtype=float)
        return tuple(float(v) for v in action.ravel())


def policy_controller(policy: Policy) -> Callable[[ControllerContext], PolicyController]:
    """A controller factory (``module:Name`` for ``--controller``) around ``policy``."""
    def build(context: ControllerContext) -> PolicyController:
        return PolicyController(context, policy)
    build.__doc__ = f"A PolicyController around {policy!r}."
    return build

