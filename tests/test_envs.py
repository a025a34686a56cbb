"""Gymnasium environments on the compiled session (issue 23)."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from tacitarm import ParameterError, RunSpec, Session  # noqa: E402
from tacitarm.envs import ENV_IDS, ReachEnv, ReachVectorEnv  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


def actions(seed: int, count: int, lanes: int | None = None, scale: float = 2.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    shape = (count, 3) if lanes is None else (count, lanes, 3)
    return rng.uniform(-scale, scale, size=shape)


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_check_env_passes_for_every_registered_id(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_a_seeded_reset_gives_the_same_bits_here_and_in_another_process():
    env = gym.make("tacitarm/LineReach-v0", motor_noise=0.05)
    code = (
        "import numpy as np, gymnasium as gym, tacitarm.envs\n"
        "env = gym.make('tacitarm/LineReach-v0', motor_noise=0.05)\n"
        "env.reset(seed=11)\n"
        "rng = np.random.default_rng(5)\n"
        "for _ in range(40):\n"
        "    obs, r, *_ = env.step(rng.uniform(-2, 2, 3))\n"
        "print(repr(obs.tobytes().hex()), repr(r))\n"
    )

    def here():
        env.reset(seed=11)
        rng = np.random.default_rng(5)
        for _ in range(40):
            obs, r, *_ = env.step(rng.uniform(-2, 2, 3))
        return f"{obs.tobytes().hex()!r} {r!r}"

    first = here()
    assert here() == first
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == first


@pytest.mark.parametrize(
    "opts",
    [{"episode_s": 2.0, "motor_noise": 0.03, "delay_s": 0.02}, {"episode_s": 2.0}],
    ids=["noise-delay", "plain"],
)
def test_vector_lanes_equal_single_envs_bit_for_bit_with_autoreset(opts):
    """Lane i of the native vector env is the single env seeded seed + i, autoreset included."""
    lanes, count = 3, 230
    venv = gym.make_vec(
        "tacitarm/LineReach-v0",
        num_envs=lanes,
        vectorization_mode="vector_entry_point",
        **opts,
    )
    acts = actions(1, count, lanes)
    vobs, _ = venv.reset(seed=20)
    v_obs, v_rew, v_end = [vobs], [], []
    for a in acts:
        o, r, te, tr, _info = venv.step(a)
        v_obs.append(o)
        v_rew.append(r)
        v_end.append(te | tr)
    assert np.any(np.array(v_end)), "the episodes of 2 s end within 230 intervals of 10 ms"
    for i in range(lanes):
        env = gym.make("tacitarm/LineReach-v0", **opts)
        obs, _ = env.reset(seed=20 + i)
        assert np.array_equal(obs, v_obs[0][i])
        ended = False
        for k, a in enumerate(acts):
            if ended:  # next-step autoreset: this step resets the lane
                obs, _ = env.reset()
                r, ended = 0.0, False
            else:
                obs, r, te, tr, _ = env.step(a[i])
                ended = te or tr
            assert np.array_equal(obs, v_obs[k + 1][i]), (i, k)
            assert r == v_rew[k][i], (i, k)


def test_residual_over_tacit_with_zero_action_is_the_tacit_run():
    env = ReachEnv(action="residual", base_controller="tacit", load_kg=0.5)
    obs, _ = env.reset(seed=0)
    for _ in range(300):
        obs, *_ = env.step(np.zeros(3))
    alone = Session(RunSpec.from_dict({"controller": "tacit", "load_kg": 0.5, "duration_s": 10.0}))
    alone.advance(3000)
    assert np.array_equal(obs, alone.observation()[0])


def test_clipped_actions_are_shown_and_a_strayed_hand_terminates():
    env = ReachEnv(max_torque=1.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step([5.0, 0.0, 0.0])
    assert info["action_clipped"] and info["action_applied"].tolist() == [1.0, 0.0, 0.0]
    _, _, _, _, info = env.step([0.5, 0.0, 0.0])
    assert not info["action_clipped"]
    env = ReachEnv(max_error_m=0.05)
    env.reset(seed=0)
    ended = False
    for _ in range(100):
        _, _, terminated, _truncated, info = env.step([0.0, 0.0, 0.0])
        if terminated:
            ended = True
            break
    assert ended and info["error_rms_m"] > 0.05


def test_bad_input_is_named():
    from gymnasium.error import ClosedEnvironmentError, ResetNeeded

    env = ReachEnv()
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(3))
    env.reset(seed=0)
    with pytest.raises(ParameterError, match=r"shape \(3,\), got shape \(2,\)"):
        env.step(np.zeros(2))
    with pytest.raises(ParameterError, match="finite"):
        env.step([np.nan, 0.0, 0.0])
    with pytest.raises(ParameterError, match="finite"):
        env.step([np.inf, 0.0, 0.0])
    env.close()
    with pytest.raises(ClosedEnvironmentError):
        env.step(np.zeros(3))
    with pytest.raises(ParameterError, match="unknown environment option 'lod_kg'"):
        ReachEnv(lod_kg=0.5)
    with pytest.raises(ParameterError, match="control_interval_s"):
        ReachEnv(control_interval_s=0.0105)
    with pytest.raises(ParameterError, match="action"):
        ReachEnv(action="velocity")
    venv = ReachVectorEnv(num_envs=2)
    with pytest.raises(ResetNeeded):
        venv.step(np.zeros((2, 3)))
    venv.reset(seed=0)
    with pytest.raises(ParameterError, match=r"shape \(2, 3\)"):
        venv.step(np.zeros(3))


def test_the_training_example_learns_on_the_vector_env(tmp_path):
    """examples/train_agent_cem.py, a few generations: the best policy beats PD alone."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).parents[1] / "examples" / "train_agent_cem.py"
    spec = importlib.util.spec_from_file_location("train_agent_cem", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    means, bests, zero = mod.train(generations=3, population=16, episode_s=2.0, seed=0)
    again = mod.train(generations=3, population=16, episode_s=2.0, seed=0)
    assert np.array_equal(means, again[0]) and np.array_equal(bests, again[1])
    assert bests.max() > zero


def test_actions_and_options_of_the_wrong_kind_are_refused():
    env = ReachEnv()
    env.reset(seed=0)
    with pytest.raises(ParameterError, match="real joint torques"):
        env.step(np.array(["1", "2", "3"]))
    with pytest.raises(ParameterError, match="real joint torques"):
        env.step(np.array([1 + 1j, 0, 0]))
    with pytest.raises(ParameterError, match="max_torque"):
        ReachEnv(max_torque=[1.0, 2.0])
    with pytest.raises(ParameterError, match="max_torque"):
        ReachEnv(max_torque="abc")
    with pytest.raises(ParameterError, match="delay_s"):
        ReachEnv(delay_s="x")
    with pytest.raises(ParameterError, match="episode_s"):
        ReachEnv(episode_s=1.0)  # shorter than one 2 s cycle of the line


def test_a_lane_being_reset_ignores_its_action_and_info_has_masks():
    venv = ReachVectorEnv(num_envs=2, max_torque=1e308)
    venv.reset(seed=0)
    obs, _, terminated, _, info = venv.step(np.array([[1e308, -1e308, 1e308], [0.0, 0.0, 0.0]]))
    assert terminated.tolist() == [True, False]
    assert info["_energy_j"].tolist() == [True, True]
    # a policy fed the diverged observation: lane 0's action is not finite, and is not used
    obs, reward, terminated, _, info = venv.step(0.1 * obs[:, :3])
    assert info["autoreset"].tolist() == [True, False] and reward[0] == 0.0
    assert np.all(np.isfinite(obs))


def test_the_info_of_a_vector_lane_is_the_info_of_a_single_env():
    """Every number the single env reports (on Python floats) is the vector lane's (compiled)."""
    lanes, count = 2, 60
    opts = {"episode_s": 2.0, "motor_noise": 0.02, "max_torque": [1.0, 2.0, 0.5]}
    venv = ReachVectorEnv(num_envs=lanes, **opts)
    venv.reset(seed=4)
    acts = actions(2, count, lanes, scale=3.0)
    vinfo = [venv.step(a)[4] for a in acts]
    assert any(i["action_clipped"].any() for i in vinfo)
    for lane in range(lanes):
        env = ReachEnv(**opts)
        env.reset(seed=4 + lane)
        for k, a in enumerate(acts):
            _, _, terminated, truncated, info = env.step(a[lane])
            for key, value in info.items():
                if key == "action_applied":
                    assert isinstance(value, np.ndarray) and value.dtype == np.float64
                    continue
                assert type(value) in (float, bool), key
                assert value == vinfo[k][key][lane], (lane, k, key)
            if terminated or truncated:  # the vector lane resets at the next step
                break


def test_huge_finite_actions_are_clipped_not_refused():
    env = ReachEnv(max_torque=2.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1e308, 1e308, -1e308]))
    assert info["action_clipped"] and info["action_applied"].tolist() == [2.0, 2.0, -2.0]
    venv = ReachVectorEnv(num_envs=2, max_torque=2.0)
    venv.reset(seed=0)
    _, _, _, _, info = venv.step(np.full((2, 3), 1e308))
    assert info["action_clipped"].tolist() == [True, True]


def test_a_vector_action_that_is_not_finite_names_its_lane():
    venv = ReachVectorEnv(num_envs=3)
    venv.reset(seed=0)
    bad = np.zeros((3, 3))
    bad[2, 1] = np.inf
    with pytest.raises(ParameterError, match=r"finite torques .* lane 2, joint 1"):
        venv.step(bad)
    with pytest.raises(ParameterError, match="real joint torques"):
        venv.step(np.full((3, 3), "a"))
    obs, *_ = venv.step(np.zeros((3, 3)).tolist())  # a list of lists is taken
    assert obs.shape == (3, 12) and obs.flags.writeable
