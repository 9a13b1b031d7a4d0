# LexDQN hyperparameters in RL Zoo's format: `sb3-lex train --algo lex_dqn --env <id>` reads the entry of <id>.
# Every key other than rl_zoo3's own (n_timesteps, n_envs, policy, normalize, env_wrapper, callback, env_kwargs,
# policy_kwargs, ...) is a LexDQN constructor argument. MultiObjectiveReward gives the objectives, highest
# priority first (info["vector_reward"], reward_space); MultiDiscreteToBox bins the Box actions (inside it).

# Ant: the recipe tuned in benchmarks/RESULTS.md ("R15-GB3-7": 7 bins, of which the first 50k steps use 3,
# observation normalisation, 5-step returns, per-dimension exploration decayed over the first 10% of the steps,
# LayerNorm, target copy every 1000 steps, gamma 0.998), 27-dim observations as in the original study, and the
# return-level rule ("LAG5" in RESULTS.md):
# on Ant the per-step rules stand still (FWD 22 and 10 at 300k steps), the lagrangian rule walks.
# lagrangian_kwargs' base_weights follow the objectives' order: [0.2, 1, 1] acts on FWD + HLT + CST while the
# constraints hold (0.2 undoes the 5 of 5FWD); for [HLT,5FWD,CST] write [1, 0.2, 1].
Ant-v4: &ant
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  callback:
    - sb3_lex.common.callbacks.RewardComponentsCallback
  env_wrapper:
    - sb3_lex.MultiObjectiveReward:
        objectives: "[5FWD,HLT,CST]"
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
  # Coarse to fine, as BinnedDQN's recipe: 3 of the 7 bins first, all 7 from 50k steps on
  bin_schedule: [[0, 3], [50000, 7]]
  selection: lagrangian
  lex_update: weighted
  # The per-objective losses at a tenth beside the weighted one, and no constraint fed by the first 30k steps'
  # (exploration's) returns: [5FWD,HLT,CST] meets its bars over three seeds so ("LAG5-f-c.1-W30k" in RESULTS.md:
  # FWD 586, 959 steps, CST -313 against the scalar agent's 254 and -491). [HLT,5FWD,CST] did better without them
  # (the study grid sets them back for that order).
  objective_loss_weight: 0.1
  lagrangian_kwargs: &ant_lagrangian
    base_weights: [0.2, 1, 1]
    # Ant's tolerances: 5% of the tracked best and 2 standard errors of the smoothed return
    tolerance: 0.05
    noise_tolerance: 2.0
    forgetting: 0.01
    relax: 0.1
    warmup_steps: 30000
  policy_kwargs:
    net_arch: [512, 128]
    layer_norm: true

Ant-v5:
  <<: *ant
  # Ant-v5 adds the 78 contact forces to its observations by default; the study used 27 dims
  env_kwargs:
    include_cfrc_ext_in_observation: false

# Other MuJoCo locomotion envs: the Ant recipe, as a starting point (not tuned)
HalfCheetah-v5: &cheetah
  <<: *ant
  lagrangian_kwargs:
    <<: *ant_lagrangian
    base_weights: 1.0
  env_wrapper:
    - sb3_lex.MultiObjectiveReward:
        objectives: "[FWD,CST]"
    - sb3_lex.MultiDiscreteToBox:
        n_bins: 7
HalfCheetah-v4: *cheetah

Hopper-v5: &hopper
  <<: *ant
  lagrangian_kwargs:
    <<: *ant_lagrangian
    base_weights: 1.0
  env_wrapper:
    - sb3_lex.MultiObjectiveReward:
        objectives: "[FWD,HLT,CST]"
    - sb3_lex.MultiDiscreteToBox:
        n_bins: 7
Hopper-v4: *hopper
Walker2d-v5: *hopper
Walker2d-v4: *hopper

# sb3_lex.common.envs.LexChoiceEnv (registered by sb3_lex.zoo): its own reward vector and reward_space, so no
# wrapper; sb3_lex.common.envs.LEX_CHOICE_HYPERPARAMS, under which the default rules find the lexicographic optimum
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
