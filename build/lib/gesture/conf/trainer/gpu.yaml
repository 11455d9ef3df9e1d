# @package _global_
# One GPU. Its batches come from pinned (page-locked) host memory, so that the copy to the GPU
# does not make the step wait for the host (data.pin_memory=false turns it off). The capture of
# the curriculum's CUDA graphs is thread-local, so the DataLoader's pin-memory thread cannot break it.
defaults:
  - /trainer/default@trainer

trainer:
  accelerator: gpu
  devices: 1
data:
  pin_memory: true
