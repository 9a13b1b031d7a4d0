"""
The main job, short: train an agent on Ant-v4 with the package's callbacks, then run its test phase.

    python -m sb3_lex.demo --timesteps 20000 --log-folder logs
    python -m sb3_lex.demo --algo lex_dqn --objectives "[5FWD,HLT,CST]" --timesteps 20000
    python -m sb3_lex.demo --resume logs/lex_dqn/Ant-v4_1 --timesteps 40000     # continue a run up to 40k steps

The run lands in ``<log-folder>/<algo>/<env>_<n>/`` (rl_zoo3's layout): ``run.json`` (label and hyperparameters),
``best_model.zip`` (by the first objective for LexDQN, the return for BinnedDQN) with ``best_model.json``,
``<env>.zip``, ``checkpoints/`` (with the replay buffer), ``evaluations.npz``, the TensorBoard events (every
episode's reward components, objectives and per-objective losses; ``tensorboard --logdir <log-folder>``) and
``test_phase/`` (episodes.csv, summary.json, trajectories.npz). The model is saved if the run is interrupted
(Ctrl-C); a killed run continues from its last checkpoint with ``--resume``.
"""

import argparse
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from sb3_lex import BinnedDQN, LexDQN, MultiDiscreteToBox, MultiObjectiveReward
from sb3_lex.common.callbacks import (
    LexEvalCallback,
    ResumableCheckpointCallback,
    RewardComponentsCallback,
    RunRecordCallback,
    load_checkpoint,
    resume_learning,
)
from sb3_lex.common.naming import make_run_record, read_run_record
from sb3_lex.test_phase import DEFAULT_TEST_EPISODES, make_test_env, run_test_phase

# The starting values of the Ant study (benchmarks/RESULTS.md), without observation normalisation, which this
# short demo does not set up; the tuned recipe is the Ant-v4 entry of zoo_hyperparams/, used by `sb3-lex train`
ANT_HYPERPARAMS: dict[str, Any] = dict(
    n_bins=5,
    learning_rate=3e-4,
    buffer_size=200_000,
    learning_starts=5_000,
    batch_size=128,
    gamma=0.99,
    train_freq=4,
    target_update_interval=2_000,
    exploration_fraction=0.2,
    exploration_final_eps=0.05,
    policy_kwargs=dict(net_arch=[512, 128]),
)


def next_run_folder(root: Path, env_id: str) -> Path:
    """``root/<env_id>_<n>`` with the first unused n, as rl_zoo3 numbers its runs."""
    runs = [int(p.name.rsplit("_", 1)[1]) for p in root.glob(f"{env_id}_*") if p.name.rsplit("_", 1)[1].isdigit()]
    return root / f"{env_id}_{max(runs, default=0) + 1}"


ALGOS: dict[str, type[BinnedDQN]] = {"binned_dqn": BinnedDQN, "lex_dqn": LexDQN}


def make_train_env(env_id: str, objectives: str | None, n_bins: int, seed: int) -> VecEnv:
    """
    :param env_id: a Box-action gymnasium env id
    :param objectives: objective spec (see ``MultiObjectiveReward``); None: the env's own reward
    :param n_bins: bins per action dimension
    :param seed: the env's seed
    :return: the training env (one env, Monitor inside the reward and action wrappers, as rl_zoo3 builds it)
    """

    def wrap(env: gym.Env) -> gym.Env:
        if objectives is not None:
            env = MultiObjectiveReward(env, objectives)
        return MultiDiscreteToBox(env, n_bins)

    return make_vec_env(env_id, n_envs=1, seed=seed, wrapper_class=wrap)


def _callbacks(
    run_folder: Path, record: dict[str, Any], n_bins: int, seed: int, eval_freq: int, n_eval_episodes: int,
    checkpoint_freq: int,
) -> list[BaseCallback]:  # fmt: skip
    eval_env = DummyVecEnv([lambda: make_test_env(record["env"], record["objectives"], n_bins)])
    eval_env.seed(seed + 1000)
    return [
        RunRecordCallback(run_folder, record),
        RewardComponentsCallback(),
        LexEvalCallback(
            eval_env, best_model_save_path=str(run_folder), log_path=str(run_folder), eval_freq=eval_freq,
            n_eval_episodes=n_eval_episodes, deterministic=True,
        ),
        ResumableCheckpointCallback(save_freq=checkpoint_freq, save_path=str(run_folder / "checkpoints")),
    ]  # fmt: skip


def _learn_and_test(model: BinnedDQN, run_folder: Path, record: dict[str, Any], timesteps: int,
                    callbacks: list[BaseCallback], resuming: bool, test_episodes: int) -> None:  # fmt: skip
    try:
        if resuming:
            resume_learning(model, timesteps, callback=callbacks)
        else:
            model.learn(timesteps, callback=callbacks)
    finally:
        # An interrupted run keeps what it learned
        model.save(run_folder / record["env"])
        print(f"Saved the model to {run_folder / record['env']}.zip")
    if test_episodes > 0:
        summary = run_test_phase(run_folder, n_episodes=test_episodes)
        print(
            f"Test phase, {test_episodes} greedy episodes: return {summary['mean_reward']:.1f} +/- "
            f"{summary['std_reward']:.1f}, cut-offs {summary['cutoffs']} (in {run_folder / 'test_phase'})"
        )


def train(
    algo: str,
    env_id: str,
    objectives: str | None,
    timesteps: int,
    log_folder: Path,
    seed: int,
    eval_freq: int,
    n_eval_episodes: int,
    test_episodes: int = DEFAULT_TEST_EPISODES,
    checkpoint_freq: int | None = None,
) -> Path:
    """
    :param algo: a key of ``ALGOS``
    :param env_id: a Box-action gymnasium env id
    :param objectives: objective spec (see ``MultiObjectiveReward``); None: the env's own reward (BinnedDQN only)
    :param timesteps: env steps to train for
    :param log_folder: the root of the runs
    :param seed: the run's seed
    :param eval_freq: steps between evaluations
    :param n_eval_episodes: episodes per evaluation
    :param test_episodes: episodes of the test phase after training (0: none)
    :param checkpoint_freq: steps between checkpoints (None: a quarter of the run)
    :return: the run folder
    """
    hyperparams = dict(ANT_HYPERPARAMS)
    n_bins = hyperparams.pop("n_bins")
    record = make_run_record(algo, env_id, ANT_HYPERPARAMS, objectives, seed, n_timesteps=timesteps)
    run_folder = next_run_folder(log_folder / algo, env_id)
    run_folder.mkdir(parents=True)
    env = make_train_env(env_id, objectives, n_bins, seed)
    model = ALGOS[algo]("MlpPolicy", env, seed=seed, verbose=1, tensorboard_log=str(run_folder), **hyperparams)
    checkpoint_freq = checkpoint_freq or max(timesteps // 4, 1)
    callbacks = _callbacks(run_folder, record, n_bins, seed, eval_freq, n_eval_episodes, checkpoint_freq)
    _learn_and_test(model, run_folder, record, timesteps, callbacks, False, test_episodes)
    return run_folder


def resume_run(
    run_folder: Path,
    timesteps: int,
    eval_freq: int,
    n_eval_episodes: int,
    test_episodes: int = DEFAULT_TEST_EPISODES,
    checkpoint_freq: int | None = None,
) -> Path:
    """
    Continue a run from its last checkpoint (model, replay buffer) up to ``timesteps`` steps in all: the timestep
    count, exploration schedule, episode count, evaluations and TensorBoard curves go on where they stopped.

    :param run_folder: the run folder (with ``run.json`` and ``checkpoints/``)
    :param timesteps: the run's total number of steps
    :return: the run folder
    """
    record = read_run_record(run_folder)
    algo, seed = record["algo"], record.get("seed") or 0
    if algo not in ALGOS:
        raise ValueError(f"{run_folder} is a {algo!r} run; the main job resumes {sorted(ALGOS)}")
    n_bins = record["hyperparams"]["n_bins"]
    record = {**record, "n_timesteps": timesteps}
    env = make_train_env(record["env"], record["objectives"], n_bins, seed)
    model = load_checkpoint(run_folder, ALGOS[algo], env)
    model.tensorboard_log = str(run_folder)  # the same run's curves, wherever the run was started from
    print(f"Resuming {run_folder} at {model.num_timesteps} steps, up to {timesteps}")
    checkpoint_freq = checkpoint_freq or max(timesteps // 4, 1)
    callbacks = _callbacks(run_folder, record, n_bins, seed, eval_freq, n_eval_episodes, checkpoint_freq)
    _learn_and_test(model, run_folder, record, timesteps, callbacks, True, test_episodes)
    return run_folder


def main(argv: list[str] | None = None) -> int:
    """
    :param argv: the arguments (default: ``sys.argv[1:]``)
    :return: the exit status
    """
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=sorted(ALGOS), default="binned_dqn")
    parser.add_argument("--env", default="Ant-v4", help="a Box-action gymnasium env id")
    parser.add_argument("--objectives", default=None, help="objective spec, e.g. '[5FWD,HLT,CST]' (needed by lex_dqn)")
    parser.add_argument("--timesteps", type=int, default=20_000, help="steps in all (with --resume: the new total)")
    parser.add_argument("--log-folder", type=Path, default=Path("logs"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-freq", type=int, default=5_000)
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--test-episodes", type=int, default=DEFAULT_TEST_EPISODES, help="test-phase episodes (0: none)")
    parser.add_argument("--checkpoint-freq", type=int, default=None, help="steps between checkpoints (a quarter of the run)")
    parser.add_argument("--resume", type=Path, default=None, help="a run folder to continue from its last checkpoint")
    args = parser.parse_args(argv)
    if args.timesteps < 1:
        parser.error(f"--timesteps must be >= 1, got {args.timesteps}")
    if args.test_episodes < 0:
        parser.error(f"--test-episodes must be >= 0, got {args.test_episodes}")
    if args.checkpoint_freq is not None and args.checkpoint_freq < 1:
        parser.error(f"--checkpoint-freq must be >= 1, got {args.checkpoint_freq}")
    if args.resume is not None:
        if not (args.resume / "run.json").is_file():
            parser.error(f"--resume {args.resume}: no run.json there (give a run folder of this job)")
        run_folder = resume_run(
            args.resume, args.timesteps, args.eval_freq, args.eval_episodes, args.test_episodes, args.checkpoint_freq
        )
    else:
        if args.algo == "lex_dqn" and args.objectives is None:
            parser.error("--algo lex_dqn needs --objectives, e.g. '[5FWD,HLT,CST]'")
        run_folder = train(
            args.algo, args.env, args.objectives, args.timesteps, args.log_folder, args.seed, args.eval_freq,
            args.eval_episodes, args.test_episodes, args.checkpoint_freq,
        )  # fmt: skip
    print(f"Run folder: {run_folder}  (TensorBoard: tensorboard --logdir {run_folder})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
