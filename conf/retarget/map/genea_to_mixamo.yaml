# Joint map: the GENEA 2022 / Talking With Hands skeleton (source) onto a Mixamo rig exported to BVH
# (joint names `mixamorig:Hips`, ...; target). `joints`: target joint -> the source joint it follows.
# Mixamo's three spine joints follow GENEA's spine0, spine1 and spine3 (the chest, where the
# shoulders hang); unlisted joints (HeadTop_End, the *4 finger tips, ToeBase) keep their rest rotation.
# For a rig without the prefix, copy this file, drop `mixamorig:` and pass map=FILE.yaml.
joints:
  "mixamorig:Hips": b_root
  "mixamorig:Spine": b_spine0
  "mixamorig:Spine1": b_spine1
  "mixamorig:Spine2": b_spine3
  "mixamorig:Neck": b_neck0
  "mixamorig:Head": b_head
  "mixamorig:LeftShoulder": b_l_shoulder
  "mixamorig:LeftArm": b_l_arm
  "mixamorig:LeftForeArm": b_l_forearm
  "mixamorig:LeftHand": b_l_wrist
  "mixamorig:LeftHandThumb1": b_l_thumb0
  "mixamorig:LeftHandThumb2": b_l_thumb1
  "mixamorig:LeftHandThumb3": b_l_thumb2
  "mixamorig:LeftHandIndex1": b_l_index1
  "mixamorig:LeftHandIndex2": b_l_index2
  "mixamorig:LeftHandIndex3": b_l_index3
  "mixamorig:LeftHandMiddle1": b_l_middle1
  "mixamorig:LeftHandMiddle2": b_l_middle2
  "mixamorig:LeftHandMiddle3": b_l_middle3
  "mixamorig:LeftHandRing1": b_l_ring1
  "mixamorig:LeftHandRing2": b_l_ring2
  "mixamorig:LeftHandRing3": b_l_ring3
  "mixamorig:LeftHandPinky1": b_l_pinky1
  "mixamorig:LeftHandPinky2": b_l_pinky2
  "mixamorig:LeftHandPinky3": b_l_pinky3
  "mixamorig:LeftUpLeg": b_l_upleg
  "mixamorig:LeftLeg": b_l_leg
  "mixamorig:LeftFoot": b_l_foot
  "mixamorig:RightShoulder": b_r_shoulder
  "mixamorig:RightArm": b_r_arm
  "mixamorig:RightForeArm": b_r_forearm
  "mixamorig:RightHand": b_r_wrist
  "mixamorig:RightHandThumb1": b_r_thumb0
  "mixamorig:RightHandThumb2": b_r_thumb1
  "mixamorig:RightHandThumb3": b_r_thumb2
  "mixamorig:RightHandIndex1": b_r_index1
  "mixamorig:RightHandIndex2": b_r_index2
  "mixamorig:RightHandIndex3": b_r_index3
  "mixamorig:RightHandMiddle1": b_r_middle1
  "mixamorig:RightHandMiddle2": b_r_middle2
  "mixamorig:RightHandMiddle3": b_r_middle3
  "mixamorig:RightHandRing1": b_r_ring1
  "mixamorig:RightHandRing2": b_r_ring2
  "mixamorig:RightHandRing3": b_r_ring3
  "mixamorig:RightHandPinky1": b_r_pinky1
  "mixamorig:RightHandPinky2": b_r_pinky2
  "mixamorig:RightHandPinky3": b_r_pinky3
  "mixamorig:RightUpLeg": b_r_upleg
  "mixamorig:RightLeg": b_r_leg
  "mixamorig:RightFoot": b_r_foot
