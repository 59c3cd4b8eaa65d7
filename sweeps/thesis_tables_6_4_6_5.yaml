# Thesis Tables 6.4 (10M transitions) and 6.5 (100k transitions): FB, VC-FB, MC-FB and FB-PERL
# averaged over the RND, DIAYN and RANDOM datasets of walker, quadruped and point-mass maze,
# 5 seeds, thesis-size networks, 1M updates each; HILP is run on the same grid for comparison.
#
# FB-PERL as the thesis ran it (section 5.2): FB-PERL-light (Alg. 5.1) on the large datasets,
# FB-PERL-regularized (Alg. 5.2) on the small ones -- hence the two exclude rules below.
# 100k runs train on a deterministic whole-episode subset of the full dataset; walker DIAYN
# holds 8.928M transitions, so its "10M" runs use all of them (as in the thesis).
# The thesis leaves maze out of Table 6.5 (no method learns it from 100k); it is run anyway.
# 5 agents x 3 domains x 3 datasets x 2 sizes x 5 seeds = 450 runs.
#
# Datasets: ExoRL buffers imported once per domain and algorithm, e.g.
#   fbperl data import-exorl ~/exorl/datasets/quadruped/diayn/buffer --domain quadruped --out data/quadruped/diayn
#
#   fbperl sweep sweeps/thesis_tables_6_4_6_5.yaml --address auto
#   fbperl report runs/thesis_tables_6_4_6_5 --thesis-table 6.4 --thesis-table 6.5 --out runs/thesis_tables_6_4_6_5/report
name: thesis_tables_6_4_6_5
description: Tables 6.4/6.5 - FB, VC-FB, MC-FB, HILP, FB-PERL on RND/DIAYN/RANDOM x 100k/10M, 5 seeds
agents: [fb, vcfb, mcfb, hilp, fbperl-light, fbperl-reg]
domains: [walker, quadruped, point_mass_maze]
datasets:
  rnd: data/{domain}/rnd
  diayn: data/{domain}/diayn
  random: data/{domain}/random
sizes: [100k, 10M]
seeds: [0, 1, 2, 3, 4]
overrides:
  net: thesis
  steps: 1000000
exclude:
  - {agent: fbperl-light, size: 100k}
  - {agent: fbperl-reg, size: 10M}
resources:
  cpus_per_run: 4
  max_retries: 3
