# @package _global_
# Lightning DDP: several GPUs on one node (devices), several nodes (num_nodes, e.g. under SLURM with
# the submitit launcher). On CPU it runs with the gloo backend: trainer.accelerator=cpu trainer.devices=2
# (add data.pin_memory=false there: batches come from pinned host memory, as in trainer=gpu).
defaults:
  - /trainer/default@trainer

trainer:
  strategy:
    _target_: lightning.pytorch.strategies.DDPStrategy
    process_group_backend: null
    find_unused_parameters: false
  accelerator: auto
  devices: 2
  num_nodes: 1
  sync_batchnorm: false
data:
  pin_memory: true
