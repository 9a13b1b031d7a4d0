# A tiny grid for checking that a machine or a cluster runs the benchmark end to end in about a minute per run:
# BinnedDQN and LexDQN (both rules) on the package's LexChoice-v0 env (sb3_lex.common.envs.LexChoiceEnv).
#
#   sb3-lex benchmark sb3_lex/benchmark/grids/smoke.yml --seeds 0-1 -o runs/smoke
#
# Format: zoo_hyperparams/grid_original.yml (the original study's grid) describes it.

env: LexChoice-v0

budgets:
  timesteps:
    test_episodes: 20
    hyperparams:
      n_timesteps: 3000

base:
  binned_dqn: &recipe
    policy: MlpPolicy
    learning_rate: !!float 1e-3
    learning_starts: 500
    batch_size: 64
    buffer_size: 10000
    train_freq: 1
    target_update_interval: 200
    exploration_fraction: 0.3
    policy_kwargs: {net_arch: [64]}
    callback:
      - sb3_lex.common.callbacks.RewardComponentsCallback
  lex_dqn: *recipe

groups:
  scalar:
    algo: binned_dqn
  lex:
    algo: lex_dqn
    axes:
      rules:
        joint: {lex_update: joint, selection: sequential}
        original: {lex_update: threshold, selection: intersection, loss_threshold: 0.5}
