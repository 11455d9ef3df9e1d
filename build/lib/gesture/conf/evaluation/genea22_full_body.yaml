# GENEA 2022 evaluation joints, full-body tier (the list: gesture/motion/joint_sets.py).
name: genea22_full_body
# Whether the report may set numbers on these joints beside the paper's (the paper's objective numbers are of this tier).
paper_tier: true
joints: ${gesture.joints:genea22_full_body}
