# SLURM through submitit, on GPUs: hydra/launcher=slurm (conf/hydra/launcher/slurm.yaml) with one GPU per
# task, e.g.
#   python -m gesture.train -m +experiment=genea22 trainer=ddp trainer.devices=4 hydra/launcher=slurm_gpu \
#       hydra.launcher.partition=gpu hydra.launcher.account=ACCOUNT model.optimizer.lr=1e-3,2e-3
defaults:
  - slurm

gpus_per_node: ${trainer.devices}
cpus_per_task: 8
mem_gb: 64
