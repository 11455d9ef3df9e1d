# Root config of `python -m gesture.export`: a BVH motion as glTF 2.0 binary (.glb), metres and +Y up.
#   python -m gesture.export motion=x.bvh [output=x.glb]
defaults:
  - common/gltf@gltf
  - hydra: in_place
  - _self_

task_name: export
motion: ???
# The .glb file; null: beside the motion, with .glb.
output: null
# Print full tracebacks for input errors instead of a one-line message.
debug: false
