# Issue 53, item 2: choosing a stability change for FB's maze recipe on data the held-out protocol does not judge
# it on (docs/studies/held-out-maze-data/README.md, "What is left"). Not run yet.
#   fbperl sweep docs/studies/held-out-maze-data/stability_selection.yaml --local --max-concurrent 2 --out runs/stability
#   fbperl report runs/stability --out runs/stability/report
#
# The two selection datasets are the recipe's own tuning data (uniform random actions held 25 steps from anywhere,
# docs/studies/maze-cpu-recipe) and the demo's data (the noisy waypoint controller, noise 1.0, held 20 steps, from
# anywhere); neither is one of the protocol's four. `base` is maze-cpu-tiles unchanged; `decay` adds one cosine
# of the learning rate down to zero over the 16k updates (beside the network average from 8k), a configuration
# change only. The variant that keeps more of its best (final / best, mean over 3 seeds x 2 datasets) is then
# judged on the protocol's four datasets with the same seeds.
name: stability_selection
description: issue 53 item 2 - maze-cpu-tiles with and without a cosine decay of the learning rate to zero, on the recipe's tuning data and the demo's data, 3 seeds
agents: [fb]
domains: [point_mass_maze]
datasets:
  hold25_anywhere:
    path: "{sweep_dir}/data/{domain}-random-hold25-anywhere-100k"
    collect: {algo: random, transitions: 100000, seed: 0, start: anywhere, episode_length: 1000, options: {hold: 25}}
  waypoint_noise1:
    path: "{sweep_dir}/data/{domain}-waypoint-hold20-noise1-anywhere-100k"
    collect: {algo: waypoint, transitions: 100000, seed: 0, start: anywhere, episode_length: 1000,
              options: {hold: 20, noise: 1.0}}
sizes: [full]
seeds: [0, 1, 2]
overrides:
  # src/fbperl/configs/maze-cpu-tiles.yaml, spelled out, with the held-out protocol's evaluation and validation
  net: demo
  batch_size: 256
  obs_norm: true
  b_input: goal
  f_tiles: 12
  q_heads: 1
  polyak: 0.01
  lr_actor: 1.0e-3
  transition_steps: 20
  discount: 0.97
  acting_average_from: 8000
  steps: 16000
  eval_every: 4000
  checkpoint_every: 4000
  validation_episodes: 0.1
  log_every: 500
  eval_episodes: 6
  eval_goal_starts: anywhere
  z_inference_states: 10000
  threads: 1
  device: cpu
variants:
  base: {}
  decay: {lr_scheduler: cosine_warm_restarts, scheduler_period: 16000, scheduler_min_lr: 0.0}
resources: {cpus_per_run: 1, max_retries: 1}
