# The benchmark's answer on the learner an Ant user picks: SB3's SAC on the weighted sum 5FWD+HLT+CST against
# LexSAC on [5FWD,HLT,CST] and on [HLT,5FWD,CST], Ant-v4, 300k steps, a test phase of 20 greedy episodes per run;
# and SAC on Ant's own reward, one seed, which checks the setup against the published 3532-3561 at 300k steps (with
# RL Zoo's entry, and with the settings of Tianshou's baseline).
#
#   sb3-lex benchmark actor_critic --points '^(scalar|lex) ' --seeds 0-2 --workers 2 -o runs/actor_critic  # 9 runs
#   sb3-lex benchmark actor_critic --points '^check' --seeds 0 --workers 2 -o runs/actor_critic             # 2 runs
#   sb3-lex benchmark actor_critic --points '^lex_health_optimum' --seeds 0-2 --workers 2 -o runs/actor_critic  # 6 runs
#
# About 2 CPU hours per run at SB3 SAC's speed (benchmarks/throughput.py); the runs resume after a stop.
# Every group but check_tianshou starts from RL Zoo's SAC entry for Ant-v4 (rl_zoo3/hyperparams/sac.yml: SAC's
# defaults, 10k random steps first); LexSAC's return-level rule is that of LexDQN's Ant entry (zoo_hyperparams/lex_dqn.yml).
# The configurations are written out here rather than read from zoo_hyperparams/, so that a later change of a zoo
# recipe does not change the study's runs (the runner refuses to resume a run whose settings changed).
#
# Format: zoo_hyperparams/grid_original.yml describes it.

env: Ant-v4

budgets:
  # 300k env steps, then 20 greedy episodes of the best model, without the inactivity cut-off (a Box action)
  main:
    test_episodes: 20
    test_patience: null
    hyperparams:
      n_timesteps: 300000

base:
  # RL Zoo's SAC entry for Ant-v4, with the reward components logged
  sac: &zoo_sac
    policy: MlpPolicy
    learning_starts: 10000
    callback:
      - sb3_lex.common.callbacks.RewardComponentsCallback
  lex_sac:
    <<: *zoo_sac
    # LexDQN's Ant entry: 0.2 undoes the 5 of 5FWD in the base weights, tolerances of 5% and 2 standard errors, and
    # no constraint fed by the first 30k steps (10k of them random)
    lagrangian_kwargs: {base_weights: [0.2, 1, 1], tolerance: 0.05, noise_tolerance: 2.0, forgetting: 0.01, relax: 0.1,
                        warmup_steps: 30000}
    # the twin critics' minimum on the weighted sum, as SAC's (the per-objective minimum's seed-0 runs, which did not
    # walk, are recorded in benchmarks/RESULTS.md, fifteenth session)
    twin_minimum: weighted_sum

groups:
  # SAC on 5 FWD + HLT + CST, the scalar baseline of the study's question
  scalar:
    algo: sac
    hyperparams:
      env_wrapper:
        - sb3_lex.MultiObjectiveReward: {objectives: "5FWD+HLT+CST", scalar_reward: sum}
    axes:
      reward:
        "[5FWD] [HLT] [CST]": {}
  lex:
    algo: lex_sac
    axes:
      order:
        "[5FWD,HLT,CST]":
          env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[5FWD,HLT,CST]"}}]
        "[HLT,5FWD,CST]":
          env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[HLT,5FWD,CST]"}}]
          lagrangian_kwargs: {base_weights: [1, 0.2, 1]}
  # LexSAC with health's known optimum, a full episode of 1000 steps, as its constraint's Jhat in place of the
  # tracked best (the bound: 950). Seed 0 of both lex orders kept health near the best it had reached, 613 and 729
  # steps, which held the constraints at their bounds without pushing health up (benchmarks/RESULTS.md,
  # eighteenth session); the known optimum was to push it up until the episodes last 950 steps.
  # Its seed 0 in both orders stood instead (stopped at 160-170k: greedy episodes of 1000 steps, 0-3 m walked): the
  # stochastic training episodes never reached 950 steps, so health's multiplier wound up (RESULTS.md, twentieth session)
  lex_health_optimum:
    algo: lex_sac
    axes:
      order:
        "[5FWD,HLT,CST]":
          env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[5FWD,HLT,CST]"}}]
          lagrangian_kwargs: {optimum: [null, 1000]}
        "[HLT,5FWD,CST]":
          env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[HLT,5FWD,CST]"}}]
          lagrangian_kwargs: {base_weights: [1, 0.2, 1], optimum: [1000, null]}
  # The same known optimum, fed by the greedy evaluation episodes (feedback: evaluation), the policy the test phase
  # measures, instead of the exploring policy's training episodes; an evaluation of 5 episodes every 5000 steps:
  #   sb3-lex benchmark actor_critic --points '^lex_health_greedy' --seeds 0 --workers 2 --train-args "--eval-freq 5000"
  # Its seed 0 in both orders walked, slowly: health's weight rose to 8-9 and the gait came late (health first 852
  # steps, FWD 544; FWD first 743 steps, FWD 662; RESULTS.md, twenty-second session)
  lex_health_greedy:
    algo: lex_sac
    axes:
      order:
        "[5FWD,HLT,CST]":
          env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[5FWD,HLT,CST]"}}]
          lagrangian_kwargs: {optimum: [null, 1000], feedback: evaluation}
        "[HLT,5FWD,CST]":
          env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[HLT,5FWD,CST]"}}]
          lagrangian_kwargs: {base_weights: [1, 0.2, 1], optimum: [1000, null], feedback: evaluation}
  # SAC on Ant-v4's own reward, one seed: the setup's check (at least 2500 at 300k steps)
  check:
    algo: sac
    axes:
      reward:
        "[ENV]": {}
  # The same with Tianshou's MuJoCo settings for SAC (its examples/mujoco/mujoco_sac.py, the source of the published
  # 3561): learning rates of 1e-3 where RL Zoo's entry has SB3's 3e-4, and a fixed entropy coefficient of 0.2 where
  # it tunes it from 1. It tells whether a missed check is the recipe's: its seed 0 scored 4735 (RL Zoo's entry: 1232;
  # RESULTS.md, twenty-third session)
  check_tianshou:
    algo: sac
    hyperparams: {learning_rate: !!float 1e-3, ent_coef: 0.2}
    axes:
      reward:
        "[ENV]": {}
  # LexSAC with check_tianshou's settings, health first, seed 0: does the recipe behind the published baseline also
  # serve the lex bars? Its seed 0's best model (150k, picked on health first) walked FWD 321 in 796 steps, its final
  # model FWD 2468 in 867 (RESULTS.md, twenty-third session)
  #   sb3-lex benchmark actor_critic --points '^lex_tianshou ' --seeds 0 --workers 1 --train-args "--eval-freq 50000"
  lex_tianshou:
    algo: lex_sac
    hyperparams: {learning_rate: !!float 1e-3, ent_coef: 0.2}
    axes:
      order:
        "[HLT,5FWD,CST]":
          env_wrapper: [{sb3_lex.MultiObjectiveReward: {objectives: "[HLT,5FWD,CST]"}}]
          lagrangian_kwargs: {base_weights: [1, 0.2, 1]}
