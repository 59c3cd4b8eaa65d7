# Thesis Table 6.3: FB, HILP and FB-PERL on the RND datasets (10M transitions) of walker,
# quadruped and point-mass maze, 5 seeds, thesis-size networks, 1M updates each (45 runs).
# FB-PERL here is FB-PERL-light (Alg. 5.1): the thesis's algorithm for large datasets.
#
# Datasets: the ExoRL RND buffers imported once per domain, e.g.
#   fbperl data import-exorl ~/exorl/datasets/walker/rnd/buffer --domain walker --out data/walker/rnd
# (relative paths below are taken from --data-root, default the current folder).
#
#   ray start --head                                  # or join an existing cluster
#   fbperl sweep sweeps/thesis_table_6_3.yaml --address auto
#   fbperl sweep status runs/thesis_table_6_3
#   fbperl report runs/thesis_table_6_3 --thesis-table 6.3 --out runs/thesis_table_6_3/report
#
# Table 6.3 reports the best evaluation during training ("best" rows of the report).
name: thesis_table_6_3
description: Table 6.3 - FB vs HILP vs FB-PERL(-light), RND 10M, 3 domains, 5 seeds, 1M updates
agents: [fb, hilp, fbperl-light]
domains: [walker, quadruped, point_mass_maze]
datasets:
  rnd: data/{domain}/rnd
sizes: [10M]
seeds: [0, 1, 2, 3, 4]
overrides:
  net: thesis
  steps: 1000000
resources:
  cpus_per_run: 4
  max_retries: 3
