# LexSAC hyperparameters in RL Zoo's format: `sb3-lex train --algo lex_sac --env <id>` reads the entry of <id>.
# Every key other than rl_zoo3's own (n_timesteps, n_envs, policy, normalize, env_wrapper, callback, env_kwargs,
# policy_kwargs, ...) is a LexSAC constructor argument. MultiObjectiveReward gives the objectives, highest priority
# first (info["vector_reward"], reward_space); LexSAC acts in the env's Box action space (no binning).

# Ant: RL Zoo's SAC entry (rl_zoo3/hyperparams/sac.yml, "mujoco-defaults": SAC's defaults, 10k random steps first)
# with the objectives and the return-level rule of LexDQN's Ant entry (lex_dqn.yml), its tolerances (5% and 2
# standard errors) included. base_weights follow the objectives' order: [0.2, 1, 1] acts on FWD + HLT + CST while
# the constraints hold (0.2 undoes the 5 of 5FWD); for [HLT,5FWD,CST] write [1, 0.2, 1]. No constraint is fed by
# the first 30k steps (10k of them random).
Ant-v4: &ant
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  learning_starts: 10000
  callback:
    - sb3_lex.common.callbacks.RewardComponentsCallback
  env_wrapper:
    - sb3_lex.MultiObjectiveReward:
        objectives: "[5FWD,HLT,CST]"
  lagrangian_kwargs:
    base_weights: [0.2, 1, 1]
    tolerance: 0.05
    noise_tolerance: 2.0
    forgetting: 0.01
    relax: 0.1
    warmup_steps: 30000
  twin_minimum: weighted_sum

Ant-v5:
  <<: *ant
  # Ant-v5 adds the 78 contact forces to its observations by default; the study used 27 dims
  env_kwargs:
    include_cfrc_ext_in_observation: false

# sb3_lex.common.envs.LexChoiceBoxEnv (registered by sb3_lex.zoo): its own reward vector and reward_space, so no
# wrapper; sb3_lex.common.envs.LEX_CHOICE_BOX_HYPERPARAMS, under which LexSAC finds the lexicographic optimum
LexChoiceBox-v0:
  n_timesteps: 1000
  policy: MlpPolicy
  callback:
    - sb3_lex.common.callbacks.RewardComponentsCallback
  learning_rate: !!float 3e-3
  learning_starts: 200
  batch_size: 128
  buffer_size: 10000
  tau: 0.02
  ent_coef: auto_0.1
  policy_kwargs:
    net_arch: [64, 64]
