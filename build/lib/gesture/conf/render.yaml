# Root config of `python -m gesture.render`: a stick-figure MP4 (with the speech) and a PNG contact
# sheet of a BVH file.
#   python -m gesture.render motion=MOTION.bvh [audio=SPEECH.wav] [natural=NATURAL.bvh]
defaults:
  - common/contact_sheet@_here_  # frames: on the contact sheet
  - hydra: in_place
  - _self_

task_name: render
# BVH file to render.
motion: ???
# Speech muxed into the video (cut or padded to the motion's duration); null: a silent video.
audio: null
# Natural-motion BVH drawn beside the motion; null: the motion alone.
natural: null
# Output MP4 and PNG; null: beside the motion, with .mp4 / .png.
video: null
sheet: null
# Print full tracebacks for input errors instead of a one-line message.
debug: false
