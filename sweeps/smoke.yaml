# A tiny sweep that checks the whole pipeline in about a minute on two CPU cores:
# 2 agents x 2 seeds on a 2000-transition random maze dataset, demo-size networks, 200 updates.
#
#   fbperl sweep sweeps/smoke.yaml --local                 # no Ray, one run after the other
#   fbperl sweep sweeps/smoke.yaml --max-concurrent 2      # Ray tasks on a local Ray instance
#   fbperl sweep sweeps/smoke.yaml --local --dataset random=PATH   # your own maze dataset
#   fbperl sweep status runs/smoke && fbperl report runs/smoke --out runs/smoke/report
#
# The dataset is collected into the sweep folder on first use (fbperl data collect --domain
# point_mass_maze --algo random --transitions 2000) unless --dataset gives another one.
name: smoke
description: pipeline check - maze, fb and fbperl-light, 2 seeds, demo nets, 200 updates
agents: [fb, fbperl-light]
domains: [point_mass_maze]
datasets:
  random:
    path: "{sweep_dir}/data/{domain}-random"
    collect: {algo: random, transitions: 2000, seed: 0}
sizes: [full]
seeds: [0, 1]
overrides:
  net: demo
  steps: 200
  batch_size: 64
  log_every: 50
  checkpoint_every: 100
  eval_every: 200
  eval_episodes: 1
  z_inference_states: 1000
  device: cpu
resources:
  cpus_per_run: 1
  max_retries: 2
