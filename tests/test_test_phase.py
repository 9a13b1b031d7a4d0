import csv
import json
import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from tbparse import SummaryReader

import sb3_lex.evaluation.test_phase as test_phase_module
from sb3_lex import BinnedDQN, LexDQN, MultiObjectiveReward
from sb3_lex.common.envs import LexChoiceEnv
from sb3_lex.common.naming import make_run_record, write_run_record
from sb3_lex.evaluation.cutoffs import (
    InactivityTermination,
    RewardCeiling,
    StepCap,
    episode_cutoff,
    wrap_cutoffs,
)


class CountingEnv(gym.Env):
    """Reward 1 per step, observation = step count; terminates at ``terminate_at`` (never when None)."""

    def __init__(self, terminate_at: int | None = None) -> None:
        self.observation_space = spaces.Box(0, np.inf, (1,), np.float32)
        self.action_space = spaces.MultiDiscrete([3, 3])
        self.terminate_at, self.t = terminate_at, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.full(1, self.t, np.float32), 1.0, self.t == self.terminate_at, False, {}


def run(env: gym.Env, actions: list) -> list[tuple[bool, bool, dict]]:
    env.reset(seed=0)
    results = []
    for action in actions:
        _, _, terminated, truncated, info = env.step(np.array(action))
        results.append((terminated, truncated, info))
        if terminated or truncated:
            break
    return results


@pytest.mark.parametrize("patience", [1, 2, 3])
def test_inactivity_cuts_exactly_at_the_patience_th_identical_action(patience):
    results = run(InactivityTermination(CountingEnv(), patience), [[1, 2]] * 10)
    assert len(results) == patience
    assert results[-1][1] and results[-1][2]["inactive_termination"] is True
    assert not any(truncated or "inactive_termination" in info for _, truncated, info in results[:-1])


def test_inactivity_does_not_cut_when_actions_change_and_counts_again_after_reset():
    env = InactivityTermination(CountingEnv(), patience=2)
    alternating = [[0, 0], [0, 1]] * 5
    assert not any(truncated for _, truncated, _ in run(env, alternating))
    # a repeat after changes: cut at the second identical step of the run, 1 + 2 steps in
    assert len(run(env, [[0, 0], [2, 2], [2, 2], [1, 1]])) == 3
    # reset forgets the last action of the previous episode
    env.reset()
    _, _, _, truncated, _ = env.step(np.array([2, 2]))
    assert not truncated


def test_a_terminal_step_is_not_marked_inactive():
    (terminated, truncated, info), *_ = run(InactivityTermination(CountingEnv(terminate_at=1), patience=1), [[0, 0]])
    assert terminated and not truncated and "inactive_termination" not in info
    assert episode_cutoff(terminated, truncated, info) == "terminated"


def test_reward_ceiling_and_step_cap_mark_their_own_flags():
    results = run(RewardCeiling(CountingEnv(), 3.0), [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1]])
    assert len(results) == 3 and results[-1][2] == {"reward_ceiling": True}
    assert episode_cutoff(*results[-1]) == "ceiling"
    results = run(StepCap(CountingEnv(), 4), [[0, i % 3] for i in range(10)])
    assert len(results) == 4 and results[-1][2] == {"step_cap": True} and episode_cutoff(*results[-1]) == "step_cap"
    # the env's own time limit is told apart from the step cap
    results = run(wrap_cutoffs(gym.wrappers.TimeLimit(CountingEnv(), 2), patience=None), [[0, 0], [0, 1], [0, 2]])
    assert episode_cutoff(*results[-1]) == "time_limit"
    with pytest.raises(ValueError, match="needs the step that ended the episode"):
        episode_cutoff(False, False, {})


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda env: InactivityTermination(env, 0), "patience must be an int >= 1, got 0"),
        (lambda env: InactivityTermination(env, 1.5), "patience must be an int >= 1, got 1.5"),
        (lambda env: RewardCeiling(env, math.inf), "ceiling must be a finite number, got inf"),
        (lambda env: RewardCeiling(env, float("nan")), "ceiling must be a finite number, got nan"),
        (lambda env: RewardCeiling(env, "100"), "ceiling must be a finite number, got '100'"),
        (lambda env: StepCap(env, 0), "max_episode_steps must be an int >= 1, got 0"),
    ],
)
def test_bad_cutoff_arguments_are_clear_errors(make, match):
    with pytest.raises(ValueError, match=match):
        make(CountingEnv())


class RecordReturns(gym.Wrapper):
    """Keeps the sums of every episode as the env itself paid them (inside every other wrapper)."""

    def __init__(self, env):
        super().__init__(env)
        self.episodes: list[np.ndarray] = []

    def reset(self, **kwargs):
        self.episodes.append(np.zeros(2))
        return self.env.reset(**kwargs)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.episodes[-1] += info["vector_reward"]
        return observation, reward, terminated, truncated, info


def test_test_episodes_sum_what_the_env_paid(tmp_path):
    model = LexDQN("MlpPolicy", MultiObjectiveReward(LexChoiceEnv(episode_length=6), "[2R0,R1]"), seed=0)
    recorder = RecordReturns(LexChoiceEnv(episode_length=6))
    env = test_phase_module.make_test_env(recorder, "[2R0,R1]", patience=3, monitor=False)
    _, summary = test_phase_module.play_test_episodes(model, env, n_episodes=7, output_dir=tmp_path, seed=1)
    with open(tmp_path / "episodes.csv") as file:
        table = list(csv.DictReader(file))
    assert len(table) == 7 == summary["n_episodes"]
    assert list(table[0]) == ["episode", "length", "return", "R0", "R1", "obj1", "obj2", "x", "y", "cutoff"]
    paid = np.array(recorder.episodes[:7])
    np.testing.assert_allclose([float(row["R0"]) for row in table], paid[:, 0], rtol=1e-5)
    np.testing.assert_allclose([float(row["obj1"]) for row in table], 2 * paid[:, 0], rtol=1e-5)
    np.testing.assert_allclose([float(row["return"]) for row in table], 2 * paid[:, 0] + paid[:, 1], rtol=1e-5)
    for row in table:  # no position on this env; the cut-off says how long the episode was
        assert row["x"] == "nan"
        if row["cutoff"] == "terminated":
            assert int(row["length"]) == 6
        else:
            assert row["cutoff"] == "inactive" and 3 <= int(row["length"]) < 6
    inactive = [row["cutoff"] == "inactive" for row in table]
    assert summary["inactive_terminations"] == pytest.approx(np.mean(inactive))
    assert summary["mean_obj1"] == pytest.approx(np.mean(2 * paid[:, 0]), rel=1e-5)
    assert sorted(np.load(tmp_path / "trajectories.npz")) == sorted(f"episode_{i}" for i in range(7))


def test_run_test_phase_on_an_ant_run_and_its_command(tmp_path, capsys):
    run_folder = tmp_path / "run"
    env = MultiObjectiveReward(gym.make("Ant-v4"), "[5FWD,HLT,CST]")
    model = BinnedDQN("MlpPolicy", env, n_bins=3, seed=0, policy_kwargs=dict(net_arch=[16]))
    model.num_timesteps = 1234
    model.save(run_folder / "best_model")
    write_run_record(run_folder, make_run_record("binned_dqn", "Ant-v4", {"n_bins": 3}, "[5FWD,HLT,CST]", seed=0))

    summary = test_phase_module.run_test_phase(run_folder, n_episodes=3, patience=None, max_episode_steps=15)
    folder = run_folder / "test_phase"
    with open(folder / "episodes.csv") as file:
        table = list(csv.DictReader(file))
    assert len(table) == 3 and json.loads((folder / "summary.json").read_text()) == summary
    trajectories = np.load(folder / "trajectories.npz")
    for i, row in enumerate(table):
        obj1, obj2, obj3 = (float(row[f"obj{k}"]) for k in (1, 2, 3))
        assert obj1 == pytest.approx(5 * float(row["FWD"]), rel=1e-5) and obj3 == pytest.approx(float(row["CST"]), rel=1e-5)
        assert float(row["return"]) == pytest.approx(obj1 + obj2 + obj3, rel=1e-4)
        path = trajectories[f"episode_{i}"]
        assert path.shape == (int(row["length"]), 2) and path[-1].tolist() == [float(row["x"]), float(row["y"])]
        assert row["cutoff"] in ("step_cap", "terminated") and int(row["length"]) <= 15
    assert summary["cutoffs"]["step_cap"] == sum(row["cutoff"] == "step_cap" for row in table)
    assert summary["mean_FWD"] == pytest.approx(np.mean([float(row["FWD"]) for row in table]))
    scalars = SummaryReader(str(folder)).scalars
    assert {"test/mean_reward", "test/mean_ep_length", "test/mean_FWD", "test/mean_obj3"} <= set(scalars["tag"])
    assert "test/inactive_terminations" not in set(scalars["tag"])  # no inactivity cut in this test phase
    assert set(scalars["step"]) == {1234}

    assert test_phase_module.main([str(run_folder), "--episodes", "2", "--max-episode-steps", "5"]) == 0
    assert "2 episodes" in capsys.readouterr().out
    with open(folder / "episodes.csv") as file:
        assert [row["cutoff"] for row in csv.DictReader(file)] in (["inactive"] * 2, ["step_cap", "inactive"],
                                                                    ["inactive", "step_cap"], ["step_cap"] * 2)  # fmt: skip
    with pytest.raises(SystemExit):
        test_phase_module.main([str(tmp_path), "--episodes", "2"])
    assert "has no run.json" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        test_phase_module.main([str(run_folder), "--episodes", "0"])
    assert "--episodes must be >= 1, got 0" in capsys.readouterr().err


def test_the_old_module_path_runs_the_same_test_phase(tmp_path):
    import subprocess
    import sys

    import sb3_lex.evaluation
    import sb3_lex.test_phase

    assert sb3_lex.test_phase.run_test_phase is sb3_lex.evaluation.run_test_phase
    assert sb3_lex.test_phase.main is test_phase_module.main
    run_folder = tmp_path / "run"
    BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=3, seed=0, policy_kwargs=dict(net_arch=[8])).save(run_folder / "best_model")
    write_run_record(run_folder, make_run_record("binned_dqn", "Pendulum-v1", {"n_bins": 3}, seed=0))
    command = [sys.executable, "-m", "sb3_lex.test_phase", str(run_folder), "--episodes", "2", "--max-episode-steps", "4"]
    completed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr
    assert "2 episodes" in completed.stdout and (run_folder / "test_phase" / "episodes.csv").is_file()
