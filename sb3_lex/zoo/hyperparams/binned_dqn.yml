# BinnedDQN hyperparameters in RL Zoo's format: `sb3-lex train --algo binned_dqn --env <id>` reads the entry of <id>.
# Every key other than rl_zoo3's own (n_timesteps, n_envs, policy, normalize, env_wrapper, callback, env_kwargs,
# policy_kwargs, ...) is a BinnedDQN constructor argument. Box envs are binned by the MultiDiscreteToBox env_wrapper
# (a VecEnv must be binned per env); MultiObjectiveReward puts the reward components in info so that
# RewardComponentsCallback logs them (episode/<COMPONENT>, episode/obj<k>, rollout/ep_<COMPONENT>_mean), and its
# `scalar_reward` says what the agent maximises ("env": the env's own reward; "sum": the weighted objectives).

# Ant: the recipe tuned in benchmarks/RESULTS.md ("R15-GB3-7": 7 bins, of which the first 50k steps use 3 (-1, 0, 1),
# observation normalisation, 5-step returns, per-dimension exploration decayed over the first 10% of the steps,
# LayerNorm, target copy every 1000 steps, gamma 0.998), on the env's own reward
# (FWD + HLT + CST on Ant-v4), with 27-dim observations as in the original study.
Ant-v4: &ant
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  callback:
    - sb3_lex.common.callbacks.RewardComponentsCallback
  env_wrapper:
    - sb3_lex.MultiObjectiveReward:
        objectives: "[FWD,HLT,CST]"
        scalar_reward: env
    - sb3_lex.MultiDiscreteToBox:
        n_bins: 7
  # Observations normalised, rewards not (LexDQN reads reward vectors; `normalize: true` would scale rewards too)
  normalize: {norm_obs: true, norm_reward: false}
  learning_rate: !!float 3e-4
  buffer_size: 200000
  learning_starts: 5000
  batch_size: 128
  gamma: 0.998
  train_freq: 4
  n_steps: 5
  target_update_interval: 1000
  exploration_fraction: 0.1
  exploration_final_eps: 0.05
  per_dimension_exploration: true
  # Coarse to fine: 3 of the 7 bins first, all 7 from 50k steps on (steadier gait, no jumps over 3 seeds: RESULTS.md)
  bin_schedule: [[0, 3], [50000, 7]]
  policy_kwargs:
    net_arch: [512, 128]
    layer_norm: true

Ant-v5:
  <<: *ant
  # Ant-v5 adds the 78 contact forces to its observations by default; the study used 27 dims
  env_kwargs:
    include_cfrc_ext_in_observation: false

# Other MuJoCo locomotion envs: the Ant recipe, as a starting point (not tuned)
HalfCheetah-v5: &mujoco
  <<: *ant
  env_wrapper:
    - sb3_lex.MultiObjectiveReward:
        objectives: "[FWD,CST]"
        scalar_reward: env
    - sb3_lex.MultiDiscreteToBox:
        n_bins: 7
HalfCheetah-v4: *mujoco

Hopper-v5: &hopper
  <<: *ant
  env_wrapper:
    - sb3_lex.MultiObjectiveReward:
        objectives: "[FWD,HLT,CST]"
        scalar_reward: env
    - sb3_lex.MultiDiscreteToBox:
        n_bins: 7
Hopper-v4: *hopper
Walker2d-v5: *hopper
Walker2d-v4: *hopper

# Small envs (tests, quick checks)
Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  callback:
    - sb3_lex.common.callbacks.RewardComponentsCallback
  env_wrapper:
    - sb3_lex.MultiDiscreteToBox:
        n_bins: 5
  learning_rate: !!float 1e-3
  buffer_size: 20000
  learning_starts: 500
  batch_size: 64
  train_freq: 1
  target_update_interval: 500
  exploration_fraction: 0.2
  policy_kwargs:
    net_arch: [64, 64]

# sb3_lex.common.envs.LexChoiceEnv (registered by sb3_lex.zoo): the scalar agent maximises the sum of the two
# objectives, whose optimum (bin 2) is not the lexicographic one
LexChoice-v0:
  n_timesteps: 5000
  policy: MlpPolicy
  callback:
    - sb3_lex.common.callbacks.RewardComponentsCallback
  learning_rate: !!float 1e-3
  learning_starts: 500
  batch_size: 64
  train_freq: 1
  target_update_interval: 200
  exploration_fraction: 0.3
  policy_kwargs:
    net_arch: [64]
