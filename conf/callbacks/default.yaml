defaults:
  - _self_

# The best checkpoint by the free-running validation L1 (what a generator is judged by) ...
model_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "epoch_{epoch:03d}"
  monitor: ${optimized_metric}
  mode: min
  save_top_k: 1
  save_last: false
  auto_insert_metric_name: false

# ... and last.ckpt after every epoch, for resuming (ckpt_path=last).
last_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: last
  monitor: null
  save_top_k: 1
  every_n_epochs: 1
  enable_version_counter: false

curriculum:
  _target_: gesture.training.curriculum.CurriculumCallback
  teacher_frames: 10
  rate: 0.01
  max_self_fed: 10

lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: epoch

progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 10
