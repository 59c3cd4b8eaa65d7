# PSM (proto successor measures, issue 22) at the size of thesis Table 6.3: the RND datasets
# (10M transitions) of walker, quadruped and point-mass maze, 5 seeds, PSM's released-code sizes
# (d = 128, batch 1024, MLP phi 256 x 2, psi = the original FB forward map, 2 heads), 1M updates
# each (15 runs), for a GPU.
#
# Datasets: the ExoRL RND buffers imported once per domain, as for sweeps/thesis_table_6_3.yaml:
#   fbperl data import-exorl ~/exorl/datasets/walker/rnd/buffer --domain walker --out data/walker/rnd
#
#   ray start --head
#   fbperl sweep sweeps/psm_thesis.yaml --address auto
#   fbperl report runs/psm_thesis --thesis-table 6.3 --out runs/psm_thesis/report
#
# Schedule: every stage every update (psm_basis_steps=0, the ports' schedule, which reproduces the
# paper's walker average). The released code's schedule -- the basis alone for 250k updates, then phi
# frozen -- is one override away, in its own sweep folder so the report keeps the thesis column
# (a sweep `variant` would rename the agent psm:NAME, which the thesis tables do not match):
#   fbperl sweep sweeps/psm_thesis.yaml --address auto --out runs/psm_thesis_release psm_basis_steps=250000
# Two more ways the release differs, each one override away (see fbperl.agents.psm): its proto actions
# lie in [-2, 0) (psm_proto_actions=release), and it trains on the first 10 % of each buffer only
# (dataset_subset=1000000 takes a deterministic 1M-transition subset of whole episodes instead; the
# report then files those runs under 1M, beside no thesis column).
#
# z_dim 128 on every domain (the release's; without it the maze's domain default would set 100); the
# maze keeps its domain discount 0.99 (the release takes gamma from its run config). Table 6.3 reports
# the best evaluation during training ("best" rows of the report).
name: psm_thesis
description: PSM at thesis size - RND 10M, walker / quadruped / maze, 5 seeds, 1M updates
agents: [psm]
domains: [walker, quadruped, point_mass_maze]
datasets:
  rnd: data/{domain}/rnd
sizes: [10M]
seeds: [0, 1, 2, 3, 4]
overrides:
  net: thesis
  steps: 1000000
  z_dim: 128
resources:
  cpus_per_run: 4
  max_retries: 3
