# The SLURM launcher's engine (submitit) on this machine: each sweep job runs as a local process.
#   python -m gesture.train -m +experiment=demo hydra/launcher=local model.optimizer.lr=1e-3,2e-3
# On a SLURM cluster the one change is hydra/launcher=slurm (pip install -e '.[slurm]' for both).
defaults:
  - submitit_local

timeout_min: 2880
nodes: 1
tasks_per_node: 1
gpus_per_node: 0
cpus_per_task: 1
