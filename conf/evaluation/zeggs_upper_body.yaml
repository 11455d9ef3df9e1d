# ZEGGS (and BEAT) skeleton evaluation joints, upper-body tier (the list: gesture/motion/joint_sets.py).
name: zeggs_upper_body
# The paper reports GENEA 2022 numbers only: none of these sits beside them.
paper_tier: false
joints: ${gesture.joints:zeggs_upper_body}
