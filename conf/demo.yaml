# Root config of `python -m gesture.demo` (what `make demo` runs): train +experiment=demo, generate,
# render and evaluate, all under `output`.
#   python -m gesture.demo [output=DIR] [trainer.max_epochs=5 ...]
# Settings of other keys go to the training (conf/train.yaml with +experiment=demo).
output: outputs/demo/${now:%Y-%m-%d_%H-%M-%S}
# Print full tracebacks for input errors instead of a one-line message.
debug: false
