# GENEA 2022 evaluation joints, upper-body tier: the full-body list without the legs
# (gesture/motion/joint_sets.py).
name: genea22_upper_body
# Whether the report may set numbers on these joints beside the paper's (the paper reports the full-body tier only).
paper_tier: false
joints: ${gesture.joints:genea22_upper_body}
