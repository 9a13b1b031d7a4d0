# The benchmark's answer: BinnedDQN on the weighted sum 5FWD+HLT+CST against LexDQN on [5FWD,HLT,CST] and on
# [HLT,5FWD,CST], Ant-v4, 300k steps, a test phase of 20 greedy episodes per run.
#
#   sb3-lex benchmark study --seeds 20-24 --workers 2 -o runs/study      # the study: 15 runs, resumable
#   sb3-lex benchmark study --seeds 0-1 --workers 2 -o runs/main         # make main: its small reproduction
#
# The protocol (docs/guide/study.rst, benchmarks/RESULTS.md's summary):
# - each group's configuration is chosen on the tuning seeds 0-2: the best three-seed row of benchmarks/RESULTS.md
#   for that group's reward and order (everything recorded there counts as tuning);
# - the scalar agent gets the best configuration measured for its own reward, as the lexicographic ones do;
# - the evaluation seeds are 20-24, on which nothing is tuned; the headline is the test phase of their best models.
#
# The configurations are written out here rather than read from zoo_hyperparams/, so that a later change of a zoo
# recipe does not change the study's runs (the runner refuses to resume a run whose settings changed).
#
# Format: zoo_hyperparams/grid_original.yml describes it.

env: Ant-v4

budgets:
  # 300k env steps, then 20 greedy episodes of the best model, without the original study's inactivity cut-off
  # (the greedy binned Ant repeats its action within a few steps, and the cut would end its episodes there)
  main:
    test_episodes: 20
    test_patience: null
    hyperparams:
      n_timesteps: 300000

base:
  # "R15" (benchmarks/RESULTS.md): 7 bins, observation normalisation, 5-step returns, per-dimension exploration
  # decayed over the first 10% of the steps, LayerNorm, target copy every 1000 steps, gamma 0.998; all 7 bins from
  # the start (no coarse stage: every group's best three-seed row is on all bins)
  binned_dqn: &r15
    policy: MlpPolicy
    callback:
      - sb3_lex.common.callbacks.RewardComponentsCallback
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
  lex_dqn:
    <<: *r15
    # the return-level rule with LexDQN's weighted update; its tolerances are Ant's (5% of the tracked best and 2
    # standard errors), written out in each point
    selection: lagrangian
    lex_update: weighted

groups:
  # BinnedDQN R15 on 5 FWD + HLT + CST: the best three-seed row for this reward (FWD 254, 773 steps, CST -491;
  # with the coarse-to-fine bins of GB3-7 the main job's seeds 0-1 reached FWD 166)
  # (each group gives its whole env_wrapper list: the reward wrapper goes inside the action wrapper)
  scalar:
    algo: binned_dqn
    hyperparams:
      env_wrapper:
        - sb3_lex.MultiObjectiveReward: {objectives: "5FWD+HLT+CST", scalar_reward: sum}
        - sb3_lex.MultiDiscreteToBox: {n_bins: 7}
    axes:
      reward:
        "[5FWD] [HLT] [CST]": {}
  lex:
    algo: lex_dqn
    axes:
      order:
        # "LAG5-f-c.1-W30k": the per-objective losses at a tenth beside the weighted one, and no constraint fed by
        # the first 30k steps (FWD 586, 959 steps, CST -313 over seeds 0-2)
        "[5FWD,HLT,CST]":
          env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[5FWD,HLT,CST]"}}, {sb3_lex.MultiDiscreteToBox: {n_bins: 7}}]
          objective_loss_weight: 0.1
          lagrangian_kwargs:
            {base_weights: [0.2, 1, 1], tolerance: 0.05, noise_tolerance: 2.0, forgetting: 0.01, relax: 0.1, warmup_steps: 30000}
        # "LAG5-h-RR.33-RH70k": the full per-objective losses, a gradient step every 3 env steps, and the output
        # layer reset every 70k steps (954 steps, FWD 377 over seeds 0-2: the health-first bar)
        "[HLT,5FWD,CST]":
          env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[HLT,5FWD,CST]"}}, {sb3_lex.MultiDiscreteToBox: {n_bins: 7}}]
          objective_loss_weight: 1.0
          lagrangian_kwargs:
            {base_weights: [1, 0.2, 1], tolerance: 0.05, noise_tolerance: 2.0, forgetting: 0.01, relax: 0.1, warmup_steps: 0}
          train_freq: 3
          callback: [{sb3_lex.common.schedules.PeriodicResetCallback: {interval: 70000, layers: 1}}]
