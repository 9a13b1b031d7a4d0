# The original study's benchmark grid, as data (report: Ant, 20 bins, 1000 training episodes, 200 test episodes).
# Every point is one run: `sb3-lex train --grid-point NAME [--budget episodes|timesteps]`; `sb3-lex grid` lists them.
#
# A point's hyperparameters (rl_zoo3's format) are `base[algo]`, then its group's `hyperparams`, then one value of
# each of the group's `axes` (in order; every combination), then the chosen `budgets` entry, merged so that:
# mappings merge key by key (policy_kwargs), `env_wrapper` and `callback` lists merge entry by entry (same class:
# its kwargs merge; a new class is appended), and any other value replaces the earlier one.
# `base[algo]` is a mapping of hyperparameters, or `zoo:<env id>`: that env's entry of zoo_hyperparams/<algo>.yml,
# read when the grid is expanded (benchmark/grids/study.yml writes its configurations out instead).
# A point's name is its group and its axis tags, e.g. "lex_original [HLT,5FWD,CST] LT-5 [512,128]".
# A budget has `hyperparams`, `test_episodes` (the test phase's greedy episodes) and `test_patience` (the test
# phase's inactivity cut-off: identical consecutive actions that end an episode; default 2, the study's; null: none).

env: Ant-v4

budgets:
  # As the study: 1000 training episodes (n_timesteps is only an upper bound: Ant episodes last <= 1000 steps),
  # then a test phase of 200 greedy episodes (`sb3-lex test-phase --episodes 200`).
  episodes:
    test_episodes: 200
    hyperparams:
      n_timesteps: 1000000
      callback:
        - stable_baselines3.common.callbacks.StopTrainingOnMaxEpisodes:
            max_episodes: 1000
  # The same points on a budget in env steps, for comparison across agents whose episodes differ in length
  timesteps:
    test_episodes: 200
    hyperparams:
      n_timesteps: 300000

# The study's recipe: Double DQN, lr 0.01, gamma 0.99, epsilon 0.9 decayed x0.99 per episode, target network copied
# at the end of every episode, 20 bins per action dimension, two hidden ReLU layers. Not given in the report, chosen
# here: the replay buffer (100k transitions), learning_starts (1000 steps), one update per step, epsilon's floor (0)
# and warm-up (10 episodes, "after several episodes").
base:
  binned_dqn: &recipe
    policy: MlpPolicy
    callback:
      - sb3_lex.common.callbacks.RewardComponentsCallback
    env_wrapper:
      - sb3_lex.MultiObjectiveReward:
          objectives: "5FWD+HLT+CST"
      - sb3_lex.MultiDiscreteToBox:
          n_bins: 20
    learning_rate: 0.01
    gamma: 0.99
    buffer_size: 100000
    learning_starts: 1000
    train_freq: 1
    target_update_interval: episode
    exploration_schedule: episodic
    exploration_initial_eps: 0.9
    exploration_decay: 0.99
    exploration_final_eps: 0.0
    exploration_warmup_episodes: 10
  lex_dqn: *recipe

# Values the groups share (YAML anchors)
definitions:
  sizes: &sizes
    # The study's [256,64] and [512,128]: hidden layer size and batch size
    "[256,64]":
      batch_size: 64
      policy_kwargs: {net_arch: [256, 256]}
    "[512,128]":
      batch_size: 128
      policy_kwargs: {net_arch: [512, 512]}

  orders: &orders
    "[5FWD,HLT,CST]": {env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[5FWD,HLT,CST]"}}]}
    "[HLT,5FWD,CST]": {env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[HLT,5FWD,CST]"}}]}
    "[ORG,HLT,CST]": {env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[ORG,HLT,CST]"}}]}
    "[HLT,ORG,CST]": {env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[HLT,ORG,CST]"}}]}
    "[CST,ORG,HLT]": {env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[CST,ORG,HLT]"}}]}

groups:
  # Scalar baselines: BinnedDQN on weighted sums, with and without bias ([NOB]), at both sizes (12 points)
  baseline:
    algo: binned_dqn
    axes:
      reward:
        "[5FWD] [HLT] [CST]": {env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "5FWD+HLT+CST"}}]}
        "[ORG] [HLT]": {env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "ORG+HLT"}}]}
        "[ORG] [HLT] [CST]": {env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "ORG+HLT+CST"}}]}
      bias:
        BIAS: {}
        NOB: {policy_kwargs: {bias: false}}
      size: *sizes
  # Lexicographic, the study's rules: loss-threshold update, intersection selection, slack 0.01 relative to each
  # objective's best value and no other tolerance (20 points)
  lex_original:
    algo: lex_dqn
    hyperparams:
      lex_update: threshold
      selection: intersection
      slack: 0.01
      absolute_slack: 0.0
      td_error_slack: 0.0
    axes:
      order: *orders
      loss_threshold:
        LT-5: {loss_threshold: 0.5}
        LT-3: {loss_threshold: 0.3}
      size: *sizes
  # The same orders with LexDQN's default rules (joint update, sequential selection, its default TD-error slack),
  # for the comparison (10 points)
  lex_default:
    algo: lex_dqn
    hyperparams:
      lex_update: joint
      selection: sequential
      slack: 0.01
    axes:
      order: *orders
      size: *sizes
