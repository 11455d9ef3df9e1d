# Run folders: outputs/<task>/<experiment>/runs/<time>; sweeps: .../multiruns/<time>/<job number>.
run:
  dir: ${paths.log_dir}/${task_name}/${experiment_name}/runs/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: ${paths.log_dir}/${task_name}/${experiment_name}/multiruns/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  chdir: false
  # The job's name (in Hydra's record, a SLURM job's name) is the task's, whichever module runs it.
  name: ${task_name}
job_logging:
  handlers:
    file:
      filename: ${hydra.runtime.output_dir}/${task_name}.log
# A run or sweep folder that cannot be made is a one-line error (exit 2), not a traceback.
callbacks:
  run_folder:
    _target_: gesture.hydra_callbacks.RunFolderCheck
