"""
The main job, short: train an agent on Ant-v4, evaluate it, save the model, checkpoints and TensorBoard logs.

    python -m sb3_lex.demo --timesteps 20000 --log-folder logs
    python -m sb3_lex.demo --algo lex_dqn --objectives "[5FWD,HLT,CST]" --timesteps 20000

The run lands in ``<log-folder>/<algo>/<env>_<n>/`` (rl_zoo3's layout): ``best_model.zip``, ``<env>.zip``,
``checkpoints/``, ``evaluations.npz`` and the TensorBoard events (``tensorboard --logdir <log-folder>``).
Checkpoints are written while training, and the model is saved if the run is interrupted (Ctrl-C).
"""

import argparse
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_lex import BinnedDQN, LexDQN, MultiDiscreteToBox, MultiObjectiveReward

# Tuned on Ant-v4, see benchmarks/RESULTS.md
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


def train(
    algo: str,
    env_id: str,
    objectives: str | None,
    timesteps: int,
    log_folder: Path,
    seed: int,
    eval_freq: int,
    n_eval_episodes: int,
) -> Path:
    """
    :param algo: a key of ``ALGOS``
    :param env_id: a Box-action gymnasium env id
    :param objectives: objective spec (see ``MultiObjectiveReward``); None: the env's own reward (BinnedDQN only)
    :return: the run folder
    """
    hyperparams = dict(ANT_HYPERPARAMS)
    n_bins = hyperparams.pop("n_bins")

    def wrap(env: gym.Env) -> gym.Env:
        if objectives is not None:
            env = MultiObjectiveReward(env, objectives)
        return MultiDiscreteToBox(env, n_bins)

    run_folder = next_run_folder(log_folder / algo, env_id)
    run_folder.mkdir(parents=True)
    env = make_vec_env(env_id, n_envs=1, seed=seed, wrapper_class=wrap)
    eval_env = make_vec_env(env_id, n_envs=1, seed=seed + 1000, wrapper_class=wrap)

    model = ALGOS[algo]("MlpPolicy", env, seed=seed, verbose=1, tensorboard_log=str(run_folder), **hyperparams)
    callbacks = [
        EvalCallback(
            eval_env, best_model_save_path=str(run_folder), log_path=str(run_folder), eval_freq=eval_freq,
            n_eval_episodes=n_eval_episodes, deterministic=True,
        ),
        CheckpointCallback(save_freq=max(timesteps // 4, 1), save_path=str(run_folder / "checkpoints"), name_prefix="model"),
    ]  # fmt: skip
    try:
        model.learn(timesteps, callback=callbacks)
    finally:
        # An interrupted run keeps what it learned
        model.save(run_folder / env_id)
        print(f"Saved the model to {run_folder / env_id}.zip")

    mean_return, std_return = evaluate_policy(model, eval_env, n_eval_episodes=n_eval_episodes, deterministic=True)
    print(f"Final deterministic evaluation over {n_eval_episodes} episodes: {mean_return:.1f} +/- {std_return:.1f}")
    return run_folder


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=sorted(ALGOS), default="binned_dqn")
    parser.add_argument("--env", default="Ant-v4", help="a Box-action gymnasium env id")
    parser.add_argument("--objectives", default=None, help="objective spec, e.g. '[5FWD,HLT,CST]' (needed by lex_dqn)")
    parser.add_argument("--timesteps", type=int, default=20_000)
    parser.add_argument("--log-folder", type=Path, default=Path("logs"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-freq", type=int, default=5_000)
    parser.add_argument("--eval-episodes", type=int, default=5)
    args = parser.parse_args()
    if args.timesteps < 1:
        parser.error(f"--timesteps must be >= 1, got {args.timesteps}")
    if args.algo == "lex_dqn" and args.objectives is None:
        parser.error("--algo lex_dqn needs --objectives, e.g. '[5FWD,HLT,CST]'")
    run_folder = train(
        args.algo, args.env, args.objectives, args.timesteps, args.log_folder, args.seed, args.eval_freq, args.eval_episodes
    )
    print(f"Run folder: {run_folder}  (TensorBoard: tensorboard --logdir {args.log_folder})")


if __name__ == "__main__":
    main()
