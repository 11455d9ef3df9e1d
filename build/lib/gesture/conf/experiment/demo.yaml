# @package _global_
# A reduced model on the embedded demo dataset (generated on first use under data/demo):
#   python -m gesture.train +experiment=demo
# The whole `make demo` (dataset, this training, generation, evaluation) took about 2 minutes on 2
# idle CPU cores, far longer on a crowded machine (docs/training.md, measured 2026-12-16).
defaults:
  - override /data: demo
  - override /trainer: cpu

experiment_name: demo

# 10 s sentences and encoder windows (model.encoder_window follows), so that the demo's 1-minute
# recordings give 7 crops each (data.crop_frames follows the window) and an epoch enough steps
# (experiments/RESULTS.md, whole_recording).
data:
  segmentation:
    max_duration_s: 10.0

model:
  encoder:
    model_dim: 64
    num_heads: 4
    key_dim: 16
    value_dim: 16
    feedforward_dim: 256
    dropout: 0.1
  decoder:
    pose_embedding_dim: 96
    hidden_size: 256
    num_layers: 2
  optimizer:
    lr: 2.0e-3

callbacks:
  curriculum:
    teacher_frames: 10
    rate: 2.0
    max_self_fed: 20

trainer:
  max_epochs: 25
  log_every_n_steps: 5
