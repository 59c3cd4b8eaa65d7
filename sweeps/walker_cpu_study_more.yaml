# The walker half of the CPU study for PSM (issue 22, item 4): the same dataset, budget and settings as
# sweeps/walker_cpu_study.yaml (fb, fbperl-light, fbperl-reg), so its report sits beside that one.
#
#   fbperl sweep sweeps/walker_cpu_study_psm.yaml --local --max-concurrent 2 --out runs/walker_cpu_study_psm
#   fbperl report runs/walker_cpu_study_psm --out runs/walker_cpu_study_psm/report
#
# PSM (its released code's method: a 2^16-policy codebook head, then the task head and TD3 actor, every stage
# every update) at net=demo ran at ~5 updates/s beside two other runs here, so 3 seeds at 20k are ~100 CPU-minutes.
name: walker_cpu_study_psm
description: CPU study, walker half - psm on the same data and budget as sweeps/walker_cpu_study.yaml, 3 seeds
agents: [psm]
domains: [walker]
datasets:
  random:
    path: "{sweep_dir}/data/{domain}-random-100k"
    collect: {algo: random, transitions: 100000, seed: 0}
sizes: [full]
seeds: [0, 1, 2]
overrides:
  net: demo
  steps: 20000
  batch_size: 256
  lr_scheduler: none
  f_dropout: 0.0
  log_every: 500
  checkpoint_every: 5000
  eval_every: 5000
  eval_episodes: 5
  z_inference_states: 10000
  device: cpu
resources:
  cpus_per_run: 1
  max_retries: 1
