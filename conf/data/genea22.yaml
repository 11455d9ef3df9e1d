# The GENEA Challenge 2022 full-body data, downloaded by the user (CC BY-NC 4.0):
# point data.root at the folder that holds trn/ val/ tst/.
# The layout (conf/data/layout/, picked with data/layout=NAME) turns data.root into recordings and
# sets data.splits: what each split is in its terms (docs/data.md).
defaults:
  - _self_
  - layout: genea2022
_target_: gesture.data.datamodule.GestureDataModule
# Settings reach the DataModule as plain dicts and lists (it keeps them as its hparams).
_convert_: all
root: ${paths.data_dir}/genea2022
cache_dir: ${paths.cache_dir}/genea2022
# How to get the data when root is missing: null means "tell the user where it comes from".
builder: null
missing_hint: >-
  The GENEA Challenge 2022 dataset is not downloadable from here: request it from the GENEA
  organisers (https://genea-workshop.github.io/2022/challenge/, data release on Zenodo,
  doi:10.5281/zenodo.6998231), unpack it and pass data.root=/path/to/genea2022 (the folder with trn/ val/ tst/)
fps: 30
audio:
  sample_rate: 24000   # a multiple of fps: hop = 800 samples exactly
  n_mfcc: 20           # MFCC 20 + delta 20 = 40 per frame (sets model.encoder.audio_dim)
  n_fft: 2048
  # Top of the mel filterbank, Hz. 8000 is the band of 16 kHz audio, which the GENEA 2022 baseline
  # loads: features (and motion) then do not depend on whether a file comes at 16, 22.05 or 44.1 kHz,
  # whose empty upper bands would otherwise shift the MFCCs. null: the full band (sample_rate / 2).
  fmax_hz: 8000
  # The log-mel floor, dB below the recording's loudest frame (librosa's default). A whole-recording
  # statistic, which a stream cannot know: null floors each frame on its own, as streaming nets need.
  top_db: 80.0
segmentation:
  max_gap_s: 0.5        # a longer pause starts a new sentence
  max_duration_s: 30.0  # sentences under 30 s (900 frames at 30 fps)
  long_sentences: drop   # or split (at the largest gap)
# The word tier of TextGrid transcripts; null: the tier named `words`, else the first interval tier.
word_tier: null
# A recording without a transcript has its sentences cut at the pauses of its audio, with the rules
# above (gesture/audio/pauses.py): frame levels (RMS dB over window_s every hop_s) above `threshold`
# of the way from the noise floor (floor_percentile of the levels) to loud speech (speech_percentile)
# are speech; speech closer than bridge_s joins, shorter than min_speech_s is dropped.
pauses:
  # The sentence rules for those speech spans, over segmentation's: real speech pauses far shorter
  # than a transcript's word gaps suggest (largest gaps measured: 0.26 s in the 28 s BEAT MP3, 0.48 s
  # in the 20 s Trinity clip; docs/data.md), so at segmentation.max_gap_s=0.5 a whole take would be
  # one sentence, dropped past max_duration_s; over-long ones are split at their longest pause.
  sentences:
    max_gap_s: 0.2
    long_sentences: split
  sample_rate: 16000
  window_s: 0.03
  hop_s: 0.01
  threshold: 0.2
  floor_percentile: 10
  speech_percentile: 95
  bridge_s: 0.1
  min_speech_s: 0.08
# Poses: 56 joints x 12 (DESIGN.md section 2); null = gesture.motion.GENEA_56 (joint_sets.py).
pose_joints: null
std_floor: 0.01
# Processes that compute missing feature-cache entries at once (a cold start); null: one per core.
cache_workers: null
# Audio may end a little before (or after) the motion: both are cropped to the frames they share,
# logged; more than this is an error naming both files. Despite its name it covers both directions:
# audio longer than the motion by more than this is an error too (it was cropped silently before
# issue 29; caches of such data made before still load, rebuilding them fails). The name stays, as
# old configs and checkpoints use it.
max_audio_shortfall_s: 1.0
# Motion at another rate than fps is resampled when cached (gesture/motion/resample.py). A BVH whose
# Frame Time does not fit its audio's length (BEAT has files that claim 24 fps for 120 fps data) is
# an error naming the rate the audio implies; set this to that rate to read such files at it instead.
motion_fps_override: null
# When motion and audio lengths differ by more than max_audio_shortfall_s, the error suggests
# motion_fps_override only if the rate the audio implies is within `tolerance` (relative) of one of
# these common mocap rates and differs from the Frame Time's by at least a factor `min_ratio`;
# otherwise it asks whether the file is the right one (a WAV cut or padded by a few seconds).
motion_rates:
  common: [24, 25, 30, 50, 60, 100, 120]
  tolerance: 0.02
  min_ratio: 1.25
min_sentence_frames: 10
# What one training sample is: `crops` (crop_frames-frame crops of whole recordings, pauses
# included, cut anew every epoch: gesture/data/crops.py), so that training sees every position of
# the encoder window and the pauses that generation must fill (experiments/RESULTS.md,
# whole_recording), or `sentences` (the paper: one transcript sentence, positions from 0 at its
# first word). Crops are as long as the encoder's window.
training_samples: crops
crop_frames: ${model.encoder_window}
batch_size: 16
# Batches are drawn from buckets of similar length (bucket = batch_size x bucket_factor sentences).
bucket_factor: 8
num_workers: 2
pin_memory: false
val_free_run_sentences: 16
# Whole val recordings (spread over the split) that each validation generates as gesture.generate
# does, scored as val/recording_l1 and val/recording_joint_cm; null: all of them. How often:
# trainer.check_val_every_n_epoch.
val_recordings: 8
# Control experiment: train on audio shuffled across sentences (the audio then carries no information).
shuffle_train_audio: false
