# Labels of TextGrid intervals that mark silence, not words (the Montreal Forced Aligner's and
# Kaldi's: sil, sp, spn, <eps>; an empty label), compared case-insensitively after trimming
# spaces: such intervals are left out of the words (gesture/data/transcripts/textgrid.py).
silence_labels: [sil, sp, spn, "<eps>", ""]
