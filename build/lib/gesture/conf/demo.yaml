# Root config of `python -m gesture.demo` (what `make demo` runs): train +experiment=demo, generate,
# render and evaluate, all under `output`.
#   python -m gesture.demo [output=DIR] [trainer.max_epochs=5 ...]
# It holds the training config of +experiment=demo, so every training setting is a demo setting
# (and goes to the training).
defaults:
  - train
  - experiment: demo
  - override hydra: in_place
  - _self_

task_name: demo
output: outputs/demo/${now:%Y-%m-%d_%H-%M-%S}
