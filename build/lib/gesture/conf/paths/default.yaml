# Every run writes under log_dir; relative paths are taken from the folder the command is run in.
root_dir: ${oc.env:GESTURE_ROOT,.}
data_dir: ${paths.root_dir}/data
cache_dir: ${paths.root_dir}/data_cache
log_dir: ${paths.root_dir}/outputs
output_dir: ${hydra:runtime.output_dir}
