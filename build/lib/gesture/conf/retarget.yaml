# Root config of `python -m gesture.retarget`: a BVH motion onto the skeleton of another BVH file.
#   python -m gesture.retarget motion=gen.bvh target=avatar.bvh output=out.bvh [map=NAME] [format=bvh,glb]
defaults:
  - common/retarget@retarget
  - common/gltf@gltf
  - hydra: in_place
  - _self_

task_name: retarget
# The motion (any BVH; the generator's are on the GENEA skeleton).
motion: ???
# A BVH file of the user's skeleton (its MOTION may have no frames): the motion is moved onto it.
target: ???
# The output; null: beside the motion, NAME_on_TARGET.bvh. Other formats take its name with their suffix.
output: null
# The joint map, target joint -> source joint: auto (the preset or same-name map that fits), a preset
# of conf/retarget/map (genea_to_zeggs, genea_to_mixamo) or a YAML file of your own (docs/character.md).
map: auto
# bvh, glb or bvh,glb.
format: bvh
# Print full tracebacks for input errors instead of a one-line message.
debug: false
