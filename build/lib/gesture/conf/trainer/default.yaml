_target_: lightning.pytorch.Trainer
default_root_dir: ${paths.output_dir}
accelerator: auto
devices: 1
# Lightning's precision: 32-true, mixed precision (bf16-mixed, 16-mixed) or the whole net in one dtype
# (bf16-true, 64-true; 16-true is refused with an optimizer eps under float16's smallest normal value,
# 6.1e-5, e.g. Adam's default 1e-8: set +model.optimizer.eps=1e-4 or use 16-mixed).
# Under mixed precision the no-grad decoder steps (curriculum look-ahead, free-running validation) stay in float32.
precision: 32-true
max_epochs: 500
gradient_clip_val: null
check_val_every_n_epoch: 1
log_every_n_steps: 10
deterministic: false
# The DataModule's length-bucketed batch sampler shards itself across processes.
use_distributed_sampler: false
# Checkpoints go to a temporary file beside the target and are renamed into place, so a killed
# run never leaves a partial last.ckpt (gesture/training/checkpoint_io.py). A killed write's temporary
# file untouched for stale_temporary_s seconds is deleted at the next save or resume in its folder.
plugins:
  - _target_: gesture.training.checkpoint_io.AtomicCheckpointIO
    stale_temporary_s: 300
