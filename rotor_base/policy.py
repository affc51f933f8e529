"""A policy (observation in, volts out) as a controller: what a Gymnasium environment
trains is what the controller kit runs.

    from rotor_base.policy import policy_controller
    MyPolicy = policy_controller(lambda obs: model.predict(obs, deterministic=True)[0])

``MyPolicy`` is then a controller like any other: ``simulate(MyPolicy, "trms")``,
``rotor_sim trms --controller my_module:MyPolicy``, ``rig trms --controller
my_module:MyPolicy``. The observation is :func:`observation` of each sample, the same
function ``rotor_compose.simulation.gym_env.TrmsEnv`` observes with, so a policy trained there sees
the same numbers on the rig (docs/controllers.md, "Learning a controller").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from rotor_base.protocols import ControllerContext, Sample

#: A policy: the observation (shape (n_angles + n_speeds,)) to the command [V].
Policy = Callable[[NDArray[np.float64]], Sequence[float] | NDArray[np.float64]]


def observation(sample: Sample, context: ControllerContext) -> NDArray[np.float64]:
    """What a policy observes of one sample: the angles from the rig's zero [rad] (the
    reading plus the scenario's encoder offsets; TRMS: from hover), then the speeds
    [rad/s], in the contract's joint order. Shape ``(len(angles) + len(speeds),)``."""
    angles = np.asarray(sample.angles, dtype=float) + np.asarray(context.encoder_offsets,
                                                                 dtype=float)
    return np.concatenate([angles, np.asarray(sample.speeds, dtype=float)])


class PolicyController:
    """A controller that asks ``policy`` for the command of each sample.

    Parameters
    ----------
    context : ControllerContext
        The rig's contract and the scenario's offsets.
    policy : callable
        Observation (:func:`observation`) to volts; a sequence or array of one value per
        command entry. Its output is handed to the plant as it is (the plant clamps a
        command beyond the limits and counts it, as for any controller).
    """

    def __init__(self, context: ControllerContext, policy: Policy) -> None:
        self.context = context
        self.policy = policy

    def command_for(self, sample: Sample) -> tuple[float, ...]:
        """The policy's command for ``sample`` [V]."""
        action = np.asarray(self.policy(observation(sample, self.context)), dtype=float)
        return tuple(float(v) for v in action.ravel())


def policy_controller(policy: Policy) -> Callable[[ControllerContext], PolicyController]:
    """A controller factory (``module:Name`` for ``--controller``) around ``policy``."""
    def build(context: ControllerContext) -> PolicyController:
        return PolicyController(context, policy)
    build.__doc__ = f"A PolicyController around {policy!r}."
    return build

