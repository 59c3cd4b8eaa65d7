# Maze recipe, round 9: keeping what single-Q FB learns. Learning-rate decay on round 8b's best setting.
#
#   fbperl sweep sweeps/maze_keep.yaml --local --max-concurrent 2 --out runs/maze_keep
#   fbperl report runs/maze_keep --out runs/maze_keep/report
#
# Round 8b (maze_single_q_stable.yaml, variant q1k10polyak01: q_heads=1, Polyak 0.01, 10-step
# transitions) gave the study's best evaluation (930 / 356 / 87 / 0 at 10k, seed 1) and far-room returns
# at 10k in two of three seeds, all gone by 30k. Here the same setting decays both learning rates
# (F/B 1e-4, actor 1e-3) along one cosine to 1e-5 over the 30k updates, so the late updates move the
# networks less: the test of "reached, then lost" being optimiser noise.
name: maze_keep
description: maze recipe round 9 - single-Q fb, Polyak 0.01, 10-step, learning rates decayed by one cosine over 30k updates, 3 seeds
agents: [fb]
domains: [point_mass_maze]
datasets:
  hold25:
    path: "{sweep_dir}/data/{domain}-random-hold25-anywhere-100k"
    collect: {algo: random, transitions: 100000, seed: 0, start: anywhere, episode_length: 1000, options: {hold: 25}}
sizes: [full]
seeds: [0, 1, 2]
overrides:
  net: demo
  steps: 30000
  batch_size: 256
  polyak: 0.01
  lr_actor: 1.0e-3
  obs_norm: true
  b_input: goal
  q_heads: 1
  transition_steps: 10
  log_every: 1000
  checkpoint_every: 10000
  eval_every: 10000
  eval_episodes: 6
  z_inference_states: 10000
  device: cpu
variants:
  q1k10cos: {lr_scheduler: cosine_warm_restarts, scheduler_period: 30000, scheduler_min_lr: 1.0e-5}
resources:
  cpus_per_run: 1
  max_retries: 1
