defaults:
  - _self_

# The best checkpoint by the free-running validation L1 (what a generator is judged by) ...
# (a resumed run keeps the best score and file of the run it resumes: gesture/training/checkpointing.py)
model_checkpoint:
  _target_: gesture.training.checkpointing.ResumableModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "epoch_{epoch:03d}"
  monitor: ${optimized_metric}
  mode: min
  save_top_k: 1
  save_last: false
  auto_insert_metric_name: false

# ... and last.ckpt after every training epoch, whatever trainer.check_val_every_n_epoch, for
# resuming (ckpt_path=last).
last_checkpoint:
  _target_: gesture.training.checkpointing.ResumableModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: last
  monitor: null
  save_top_k: 1
  every_n_epochs: 1
  save_on_train_epoch_end: true
  enable_version_counter: false

# Every checkpoint holds the random generators' states, restored on resume (exact resume, dropout included).
rng_state:
  _target_: gesture.training.checkpointing.RngStateCallback

# The paper's curriculum (after Dance Revolution): p = floor(epoch x rate) self-fed frames, at most
# max_self_fed, then teacher_frames teacher-forced ones, repeating.
curriculum:
  _target_: gesture.training.curriculum.CurriculumCallback
  teacher_frames: 10
  rate: 0.01
  max_self_fed: 10
  # null: p = floor(epoch x rate), as above; at 500 epochs p ends at 4, never at max_self_fed.
  # A fraction f of trainer.max_epochs: p grows linearly to max_self_fed at epoch f x max_epochs
  # (rate is then ignored), so the schedule scales with the run's length.
  reach_cap_at: null

# A figure of this joint's height in a free-running val sentence, generated and natural, after each
# validation (loggers that take figures: TensorBoard). joint: null picks the first of
# joint_candidates that is a pose joint (GENEA: b_r_wrist; ZEGGS/BEAT: RightHand); a joint that is
# not a pose joint is an error before training starts.
free_run_figure:
  _target_: gesture.training.figures.FreeRunFigure
  joint: null
  joint_candidates: [b_r_wrist, RightHand, RightWrist, right_wrist, rWrist]

lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: epoch

progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 10
