# Root config of `python -m gesture.evaluate`: the GENEA 2022 objective metrics of generated motion
# against natural motion, written to `output` as metrics.json / .csv / .md and PNG plots.
#   python -m gesture.evaluate natural=DIR generated=DIR output=DIR
#   generated=[DIR_A,DIR_B]  or  'generated={fsf: DIR_A, baseline: DIR_B}'  for several conditions
#   evaluation=genea22_upper_body  for the upper-body joint list; positions=genea_official and
#   metrics.hellinger_mode=genea_official  to reproduce the organisers' numbers
# Folders hold NAME.bvh files, or NAME.npy position files (frames, 3 x joints) as the official tools write.
# Train an FGD model once and reuse it:  python -m gesture.evaluation.fgd natural=DIR fgd_model=FILE
defaults:
  - _self_
  - paths: default
  - evaluation: genea22_full_body

task_name: evaluate
# Natural (ground-truth) motion; generated files pair with it by name.
natural: ???
# A folder, a list of folders (conditions named after the folders) or a map name -> folder;
# null evaluates natural motion against itself only.
generated: null
output: ${paths.log_dir}/evaluate/${now:%Y-%m-%d_%H-%M-%S}
# Joint positions from BVH: `fk` (true forward kinematics) or `genea_official` (the organisers'
# convention, each bone doubled; reproduces the published numbers).
positions: fk
# Print full tracebacks for input errors instead of a one-line message.
debug: false

metrics:
  _target_: gesture.evaluation.metrics.MetricSettings
  fps: 30
  # Speed histogram: bins of 0.05 cm/s from 0 to 49 cm/s; faster speeds are not counted.
  bin_width: 0.05
  max_speed: 49.0
  # `joints`: speeds of real joints; `genea_official`: the official script's grouping (it drops
  # the first 8 flattened columns and groups the rest by 3, straddling joints).
  hellinger_mode: joints
  official_drop_columns: 8
  constant_std: 1.0e-8
  cca_max_iter: 1500
  # BLAS threads while fitting CCA (null: the library default, which oversubscribes shared cores).
  cca_blas_threads: 1

# A model written by `python -m gesture.evaluation.fgd` (it carries its own chunk lengths); when
# null, one is trained on the natural folder with the settings below (logged, a few seconds on CPU)
# and saved to ${output}/fgd_autoencoder.pt. Set fgd=null to skip FGD.
fgd_model: null
fgd:
  _target_: gesture.evaluation.fgd.FGDSettings
  chunk_lengths: [30, 60, 90]
  chunk_stride: 0.5
  hidden_channels: 32
  latent_dim: 32
  train_steps: 200
  batch_size: 32
  learning_rate: 2.0e-3
  velocity_weight: 1.0
  std_floor: 1.0e-2
  seed: 1234

hydra:
  run:
    dir: ${output}
  job:
    chdir: false
  # An output folder that cannot be made is a one-line error (exit 2), not a traceback.
  callbacks:
    run_folder:
      _target_: gesture.hydra_callbacks.RunFolderCheck
