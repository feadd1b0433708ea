# The rows of the results tables: `python -m memnav.eval report` builds them from these
# episodes files (this folder) and writes them into docs/results.md and README.md between
# their `<!-- report:NAME -->` markers; `--check` (a test of the suite) fails where a doc
# differs. A row's command comes from its file's provenance header. `wall`: the policy's
# wall time on the 2-core VM (clone + PPO, after the shared stages), as the run measured it.
# `readme: true` rows also go into the README's short table.
tables:
  test400:
    title: "Test split, 8 held-out houses × 50 episodes (easy / medium / hard / extra round robin), greedy, 500 steps"
    protocol: test400
    rows:
      - {label: "RL baseline + near input, seed 0", file: hard05_seed0_rl_baseline_near_input.json, wall: "33 min", readme: true}
      - {label: "RL baseline + near input, seed 1", file: hard05_seed1_rl_baseline_near_input.json, wall: "24 min"}
      - {label: "RL baseline + near input, seed 2", file: hard05_seed2_rl_baseline_near_input.json, wall: "33 min"}
      - {label: "RL baseline + near input, seed 0, run again on 2026-12-24 through the runner from an empty --out", file: test400_seed0_rl_baseline_cpu_2026-12-24.json, wall: "clone 5.5 + PPO 17.2 min (12 min of it beside a test run; alone ~140 env steps/s)"}
      - {label: "+ data augmentation + near input, seed 0", file: hard05_seed0_data_aug_near_input.json, wall: "45 min (clone 16.7 + PPO 27.9)", readme: true}
      - {label: "+ data augmentation + near input, seed 0, run again on 2026-12-24 through the runner (goal-bearing and near-goal stages retrained)", file: test400_seed0_data_aug_cpu_2026-12-24.json, wall: "clone 12.7 + PPO 22.7 min", readme: true}
      - {label: "+ data augmentation + near input, seed 0, on the expert data at scale (goal perception; 1,200 episodes of all four bins, one DAgger round)", file: test400_seed0_data_aug_scale_cpu.json, wall: "clone 18.9 + PPO 23.8 min"}
      - {label: "+ data augmentation + near input, seed 0, clone on all four bins (the row's stages; 1,200 episodes of all four bins, one DAgger round)", file: test400_seed0_data_aug_all_bins_cpu.json, wall: "clone 28.7 + PPO 22.0 min"}
      - {label: "the same recipe's clone alone, no PPO (its clone_test stage)", file: test400_seed0_data_aug_all_bins_cpu_clone.json, wall: "clone 28.7 min"}
      - {label: "+ data augmentation + near input, seed 0, PPO on the act-time augmentation draw (model.augment_replay; the row's stages, its clone trained again)", file: test400_seed0_data_aug_replay_cpu.json, wall: "clone 12.8 + PPO 34.8 min (beside CI; ~19 alone)"}
      - {label: "+ data augmentation + near input, seed 0, twice the PPO env steps (107,520) on the act-time augmentation draw, the learning-curve recipe (its clone's weights equal the rows' rerun's)", file: test400_seed0_data_aug_curve_cpu.json, wall: "clone 20.8 + PPO 53.6 min (with 5 val passes of 48 episodes, beside other runs)"}
      - {label: "+ data augmentation + near input, seed 0, clone on all four bins, PPO on the act-time augmentation draw (model.augment_replay)", file: test400_seed0_data_aug_all_bins_replay_cpu.json, wall: "clone 28.7 + PPO 18.4 min"}
      - {label: "+ data augmentation + near input, seed 1, clone on all four bins, PPO on the act-time augmentation draw (model.augment_replay)", file: test400_seed1_data_aug_all_bins_replay_cpu.json, wall: "clone 49.3 (beside CI) + PPO 14.9 min"}
      - {label: "+ data augmentation + near input, seed 0, clone on all four bins with the expert stopping under 0.4 m, PPO on the act-time augmentation draw with failed-STOP cost 0.25", file: test400_seed0_data_aug_all_bins_replay_deep_stop25_cpu.json, wall: "clone 29 + PPO 14.1 min"}
      - {label: "+ data augmentation + near input, seed 0, clone on all four bins with the expert stopping under 0.4 m, failed-STOP cost 0.25, STOPs refused under p(near) 0.9 (test-time veto by the near-goal detector)", file: test400_seed0_data_aug_all_bins_replay_deep_stop25_veto_cpu.json, wall: "clone 29 + PPO 14.1 min (test 21 min)", readme: true}
      - {label: "+ episodic memory + near input, seed 0", file: hard05_seed0_ep_memory_near_input.json, wall: "PPO 17 min; clone 73 min beside other runs (seed 1's alone: 21)", readme: true}
      - {label: "+ episodic memory + near input, seed 1", file: hard05_seed1_ep_memory_near_input.json, wall: "41 min"}
      - {label: "+ episodic memory + near input, seed 2", file: hard05_seed2_ep_memory_near_input.json, wall: "37 min"}
      - {label: "+ long-term memory + near input, seed 0", file: hard05_seed0_lt_memory_near_input.json, wall: "53 min"}
      - {label: "+ episodic memory with augmentation + near input, seed 0 (the paper's variant)", file: hard05_seed0_ep_memory_aug_near_input.json, wall: "57 min (clone 22.9 + PPO 33.8)", readme: true}
    references:
      - {label: "SPTM (paper's appendix D; explores each house first, ends by itself within 1 m)", file: test400_sptm.json, readme: true}
      - {label: "best blind walker (tuned on these episodes: forward × 8, then STOP)", file: test400_blind.json, readme: true}
      - {label: "oracle (the shortest-path follower)", file: test400_oracle.json}
    paper:
      source: "the paper's Table 1 (Habitat + Gibson, 500M env steps per model on GPUs; no extra bin)"
      groups: [easy, medium, hard, overall]
      rows:
        "Ours (episodic memory, RGB), the paper": {easy: [0.78, 0.63], medium: [0.70, 0.57], hard: [0.60, 0.48], overall: [0.69, 0.56]}
        "SPTM, the paper": {easy: [0.64, 0.35], medium: [0.52, 0.27], hard: [0.36, 0.19], overall: [0.51, 0.27]}
  test400_nosliding:
    title: "The test split's 400 episodes with sliding off (Habitat's allow_sliding=False: a blocked move leaves the pose unchanged), greedy, 500 steps"
    protocol: test400_nosliding
    rows:
      - {label: "+ data augmentation + near input, seed 0, run again on 2026-12-24 (the policy of that row of the test400 table)", file: test400_nosliding_seed0_data_aug_cpu_2026-12-24.json, wall: "clone 12.7 + PPO 22.7 min"}
