# SLURM through submitit: pip install -e '.[slurm]', then
#   python -m gesture.train -m +experiment=genea22 hydra/launcher=slurm trainer=ddp trainer.devices=4
# Each sweep job becomes one SLURM job; Lightning picks up the SLURM environment for DDP.
defaults:
  - submitit_slurm

timeout_min: 2880
nodes: 1
tasks_per_node: ${trainer.devices}
gpus_per_node: ${trainer.devices}
cpus_per_task: 8
mem_gb: 64
partition: null
