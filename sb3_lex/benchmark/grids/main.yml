# The README's main job: a small real benchmark on Ant-v4 - BinnedDQN on the weighted sum 5FWD+HLT+CST against
# LexDQN on two reward orders - sized for about 30 minutes on 2 cores with two seeds (6 runs, 2 at a time):
#
#   sb3-lex benchmark main --seeds 0-1 --workers 2 -o runs/main
#
# Format: zoo_hyperparams/grid_original.yml describes it. The recipe below is the Ant-v4 entry of
# zoo_hyperparams/{binned_dqn,lex_dqn}.yml (benchmarks/RESULTS.md); keep the two in step when the recipe changes.

env: Ant-v4

budgets:
  # 300k env steps: the budget at which BinnedDQN's agents leave the standing optimum (benchmarks/RESULTS.md),
  # then a test phase of 20 greedy episodes without the original study's inactivity cut-off (the greedy binned Ant
  # repeats its action within a few steps, and the cut would end its episodes there)
  main:
    test_episodes: 20
    test_patience: null
    hyperparams:
      n_timesteps: 300000

base:
  binned_dqn: &recipe
    policy: MlpPolicy
    env_wrapper:
      - sb3_lex.MultiObjectiveReward:
          objectives: "5FWD+HLT+CST"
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
    policy_kwargs:
      net_arch: [512, 128]
      layer_norm: true
    callback:
      - sb3_lex.common.callbacks.RewardComponentsCallback
  lex_dqn:
    <<: *recipe
    slack: 0.01

groups:
  # The scalar agent: BinnedDQN maximising 5 FWD + HLT + CST
  scalar:
    algo: binned_dqn
    axes:
      reward:
        "[5FWD] [HLT] [CST]": {}
  # The lexicographic agent, LexDQN's default rules (joint update, sequential selection), on two orders
  lex:
    algo: lex_dqn
    axes:
      order:
        "[5FWD,HLT,CST]": {env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[5FWD,HLT,CST]"}}]}
        "[HLT,5FWD,CST]": {env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[HLT,5FWD,CST]"}}]}
