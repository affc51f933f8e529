"""The TRMS as a Gymnasium environment (issue 22, point 5): it passes Gymnasium's own
checker, and a policy run in it is, to the bit, the same policy run as a controller."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from numpy.testing import assert_array_equal

from rotor_base.errors import ConfigError
from rotor_base.policy import observation, policy_controller
from rotor_compose.simulation.any_controller import simulate
from rotor_compose.simulation.gym_env import HeliEnv, TrmsEnv

HOVER = np.array([1.3591, 0.6202])          # rotor_analysis trms: hover voltages [V]


def pd_policy(obs: np.ndarray) -> np.ndarray:
    """A stateless policy (proportional on the angles, damping on the rotor speeds):
    anything obs -> volts will do; this one keeps the beam near hover."""
    return HOVER + np.array([-4.0 * obs[0] - 0.002 * (obs[2] - 200.9),
                             -3.0 * obs[1] - 0.002 * (obs[3] - 152.9)])


def test_the_environment_passes_gymnasiums_checker() -> None:
    env = TrmsEnv("pitch_disturbance", duration=0.5)
    check_env(env, skip_render_check=True)
    assert env.action_space.shape == (2,)
    assert_array_equal(env.action_space.low, [-2.5, -2.5])
    assert_array_equal(env.action_space.high, [2.5, 2.5])


@pytest.mark.parametrize(("scenario", "seed"), [("pitch_disturbance", 0), ("start_offset", 3)])
def test_a_policy_in_the_environment_is_the_same_policy_as_a_controller(scenario, seed
                                                                        ) -> None:
    """Step the environment with the policy, run policy_controller(policy) through
    simulate(): the same observations, commands and sample times, bit for bit, and the
    episode ends where simulate's run ends."""
    duration = 3.0
    env = TrmsEnv(scenario, duration=duration)
    obs, info = env.reset(seed=seed)
    times, seen, sent = [info["t"]], [obs], []
    truncated = False
    while not truncated:
        action = pd_policy(obs)
        sent.append(action)
        obs, reward, terminated, truncated, info = env.step(action)
        assert not terminated
        assert reward == pytest.approx(-float(np.sum(obs[:2] ** 2)))
        if not truncated:
            times.append(info["t"])
            seen.append(obs)
    run = simulate(policy_controller(pd_policy), "trms", scenario, seed=seed,
                   duration=duration)
    rows = run.rows
    assert len(rows) == len(sent)
    assert_array_equal(rows[:, 0], times)
    offsets = env.context.encoder_offsets
    assert_array_equal(np.column_stack([rows[:, 1:3] + offsets, rows[:, 3:5]]), seen)
    assert_array_equal(rows[:, 5:7], np.clip(sent, -2.5, 2.5))
    assert run.summary["watchdog_trips"] == 0


def test_the_same_seed_gives_the_same_episode_and_another_seed_another() -> None:
    env = TrmsEnv("from_rest", duration=0.2)

    def episode(seed: int) -> np.ndarray:
        obs, _ = env.reset(seed=seed)
        out, done = [obs], False
        while not done:
            obs, _, _, done, _ = env.step(pd_policy(obs))
            out.append(obs)
        return np.array(out)

    assert_array_equal(episode(5), episode(5))
    assert not np.array_equal(episode(5), episode(6))     # tachometer noise
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(2))


def test_the_observation_is_the_angles_from_hover_and_the_speeds() -> None:
    env = TrmsEnv("start_offset", duration=0.1)
    obs, _ = env.reset(seed=0)
    # start_offset releases the beam at pitch +0.3 rad and yaw -0.3 rad from hover.
    assert obs[:2] == pytest.approx([0.3, -0.3], abs=2e-3)
    assert obs[2:] == pytest.approx([200.9, 152.9], abs=5.0)     # rotors at hover speed
    sample_obs = observation(type("S", (), {"angles": (0.0, 0.0), "speeds": (1.0, 2.0)})(),
                             env.context)
    assert_array_equal(sample_obs, [*env.context.encoder_offsets, 1.0, 2.0])


def test_a_bad_scenario_or_weight_is_refused() -> None:
    with pytest.raises(ConfigError, match="no_such"):
        TrmsEnv("no_such")
    with pytest.raises(ConfigError, match=r"effort_weight -1\.0"):
        TrmsEnv(effort_weight=-1.0)


# --- the helicopter ---------------------------------------------------------------------
def heli_policy(obs: np.ndarray) -> np.ndarray:
    """Stateless: collective on the elevation error, differential on pitch (obs: elevation,
    pitch, travel, then the reference's elevation and travel)."""
    collective = 2.1 + 4.0 * (obs[3] - obs[0])
    differential = -1.5 * obs[1] + 0.5 * (obs[4] - obs[2])
    return np.array([collective + differential, collective - differential])


def test_the_helicopter_environment_passes_gymnasiums_checker() -> None:
    env = HeliEnv("nominal", duration=0.5)
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (5,)
    assert_array_equal(env.action_space.low, [0.0, 0.0])
    assert_array_equal(env.action_space.high, [5.0, 5.0])


@pytest.mark.parametrize(("scenario", "seed"), [("nominal", 0), ("paper_comparison", 2)])
def test_a_helicopter_policy_in_the_environment_is_the_same_policy_as_a_controller(
        scenario, seed) -> None:
    """The observations are the readings and the reference simulate() tracks (its rows'
    columns 1-5), the commands those simulate() holds, bit for bit; the reward is minus the
    squared tracking errors."""
    duration = 2.0
    env = HeliEnv(scenario, duration=duration)
    obs, info = env.reset(seed=seed)
    times, seen, sent, truncated = [info["t"]], [obs], [], False
    while not truncated:
        action = heli_policy(obs)
        sent.append(action)
        obs, reward, _, truncated, info = env.step(action)
        assert reward == pytest.approx(-float(np.sum((obs[3:5] - obs[[0, 2]]) ** 2)))
        if not truncated:
            times.append(info["t"])
            seen.append(obs)
    run = simulate(policy_controller(heli_policy), "heli3dof", scenario, seed=seed,
                   duration=duration)
    assert len(run.rows) == len(sent)
    assert_array_equal(run.rows[:, 0], times)
    assert_array_equal(run.rows[:, 1:6], seen)
    assert_array_equal(run.rows[:, 8:10], np.clip(sent, 0.0, 5.0))
