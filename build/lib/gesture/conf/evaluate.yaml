# Root config of `python -m gesture.evaluate`: the GENEA 2022 objective metrics of generated motion
# against natural motion, written to `output` as metrics.json / .csv / .md and PNG plots.
#   python -m gesture.evaluate natural=DIR generated=DIR output=DIR
#   generated=[DIR_A,DIR_B]  or  'generated={fsf: DIR_A, baseline: DIR_B}'  for several conditions
#   evaluation=genea22_upper_body  for the upper-body joint list; positions=genea_official and
#   metrics.hellinger_mode=genea_official  to reproduce the organisers' numbers
# Folders hold NAME.bvh files, or NAME.npy position files (frames, 3 x joints) as the official tools write.
# The report says which of its numbers can be set beside the paper's (beside_paper).
# Train an FGD model once and reuse it:  python -m gesture.evaluation.fgd natural=DIR fgd_model=FILE
# (conf/fgd.yaml: these settings, its own run folder outputs/fgd/<time>)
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
# The convention .npy position files are in: `genea_official` (the organisers' files) or `fk`.
# Folders written by export_positions carry a record of theirs (positions.json beside them),
# which wins over this setting.
npy_positions: genea_official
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

# Frames from BVH in the `genea_official` convention: drop each file's last frame, as the organisers'
# pipeline does (PyMO's DownSampler keeps frames [0:-1] even from 30 to 30 fps), so BVH input gives
# the numbers their .npy position files give.
official_drop_last_frame: true
# Write the positions evaluated as NAME.npy files (frames, 3 x joints), cm, one folder per condition
# (layout below), for the organisers' scripts; null writes none.
export_positions: null
export_layout:
  _target_: gesture.evaluation.export.ExportLayout
  natural: GroundTruth
  condition_prefix: Cond_

# FGD chunks are normalised per column by the organisers' published natural-motion mean/std (the
# tier whose joint list is the evaluation joints) for positions in their convention (genea_official
# BVH or .npy files); a missing file is then an error. For fk positions, with fgd_statistics=null or
# without such a tier, by natural motion's own (logged, and the report says raw FGD cannot then be
# set beside published numbers). The default is found beside the checkout, whatever the working folder.
fgd_statistics: ${gesture.checkout:}/../shared/data/genea2022_skeleton/genea2022_eval_positions_mean_std.json
# Raw-data-space FGD (no model): the Fréchet distance of the flattened normalised chunks, as the
# organisers compute it. Chunks of n frames start every n x chunk_stride frames at
# range(0, len - n, stride) in each file. raw_fgd=null skips it.
raw_fgd:
  _target_: gesture.evaluation.frechet.ChunkSettings
  chunk_lengths: [30, 60, 90]
  chunk_stride: 0.5
  std_floor: 1.0e-2

# A model written by `python -m gesture.evaluation.fgd` (it carries its own chunk lengths, position
# convention and joints, and is refused for others); when null, one is trained on the natural
# folder with the settings below (logged) and saved to ${output}/fgd_autoencoder.pt.
# Set fgd=null to skip feature-space FGD.
fgd_model: null
fgd:
  _target_: gesture.evaluation.fgd.FGDSettings
  chunk_lengths: [30, 60, 90]
  chunk_stride: 0.5
  std_floor: 1.0e-2
  # `genea2022`: the organisers' autoencoder (below); `small`: a lighter net.
  architecture: genea2022
  latent_dim: 32
  genea2022:
    _target_: gesture.evaluation.fgd_nets.Genea2022Architecture
    conv_channels: [128, 64, 64]
    downsample: [false, false, true]
    conv_kernel: 3
    downsample_kernel: 4
    downsample_stride: 2
    code_channels: 32
    encoder_mlp: [256, 128]
    decoder_mlp: [64]
    seed_channels: 4
    decoder_channels: 32
    decoder_blocks: 2
    conv_negative_slope: 0.2
    # Their MLPs write LeakyReLU(True): True is taken as the slope, 1.0, i.e. the identity.
    mlp_negative_slope: 1.0
  small:
    _target_: gesture.evaluation.fgd_nets.SmallArchitecture
    hidden_channels: 32
    negative_slope: 0.2
  # The organisers' recipe: Adam, shuffled batches, the last short batch dropped; loss per chunk =
  # mean L1 + velocity_weight x mean L1 of frame differences, summed over the batch.
  epochs: 50
  batch_size: 64
  drop_last: true
  learning_rate: 5.0e-4
  betas: [0.5, 0.999]
  velocity_weight: 1.0
  seed: 1234
  log_every_epochs: 10

hydra:
  run:
    dir: ${output}
  job:
    chdir: false
    name: ${task_name}
  # An output folder that cannot be made is a one-line error (exit 2), not a traceback.
  callbacks:
    run_folder:
      _target_: gesture.hydra_callbacks.RunFolderCheck
