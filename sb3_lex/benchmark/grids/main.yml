# The README's main job: a small real benchmark on Ant-v4 - BinnedDQN on the weighted sum 5FWD+HLT+CST against
# LexDQN on two reward orders - 1-2 h on 2 cores with two seeds (6 runs, 2 at a time):
#
#   sb3-lex benchmark main --seeds 0-1 --workers 2 -o runs/main
#
# Format: zoo_hyperparams/grid_original.yml describes it. The recipe is not copied here: each algorithm's base is
# the Ant-v4 entry of zoo_hyperparams/{binned_dqn,lex_dqn}.yml (benchmarks/RESULTS.md), read when the grid is
# expanded, so that a change of the recipe there changes these runs.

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
  binned_dqn: zoo:Ant-v4
  lex_dqn: zoo:Ant-v4

groups:
  # The scalar agent: BinnedDQN maximising 5 FWD + HLT + CST (the zoo entry's agent maximises the env's reward)
  scalar:
    algo: binned_dqn
    hyperparams:
      env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "5FWD+HLT+CST", scalar_reward: sum}}]
    axes:
      reward:
        "[5FWD] [HLT] [CST]": {}
  # The lexicographic agent on two orders, with the zoo entry's return-level rule (selection: lagrangian,
  # lex_update: weighted). Its base weights follow the order: both act on FWD + HLT + CST while the constraints hold
  lex:
    algo: lex_dqn
    axes:
      order:
        "[5FWD,HLT,CST]":
          env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[5FWD,HLT,CST]"}}]
          lagrangian_base_weights: [0.2, 1, 1]
        "[HLT,5FWD,CST]":
          env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[HLT,5FWD,CST]"}}]
          lagrangian_base_weights: [1, 0.2, 1]
          # Health first, the full per-objective losses and no warm-up stayed healthier over three seeds ("LAG5-h",
          # 920 steps, against 802 with the zoo entry's 0.1 and 30k: "LAG5-h-c.1-W30k" in RESULTS.md)
          objective_loss_weight: 1.0
          lagrangian_warmup_steps: 0
