# Hydra for the commands that make no run folder (render, synthetic, demo): the job runs in the
# folder the command is run in, and Hydra writes nothing there (no .hydra/ record, no log file).
defaults:
  - override job_logging: console
run:
  dir: .
output_subdir: null
job:
  chdir: false
  name: ${task_name}
