# Lightning DDP: several GPUs on one node (devices), several nodes (num_nodes, e.g. under SLURM with
# the submitit launcher). On CPU it runs with the gloo backend: trainer.accelerator=cpu trainer.devices=2.
defaults:
  - default

strategy:
  _target_: lightning.pytorch.strategies.DDPStrategy
  process_group_backend: null
  find_unused_parameters: false
accelerator: auto
devices: 2
num_nodes: 1
sync_batchnorm: false
