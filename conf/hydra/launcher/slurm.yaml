# SLURM through submitit, on CPUs (pip install -e '.[slurm]'; conf/hydra/launcher/slurm_gpu.yaml for GPUs):
#   python -m gesture.train -m +experiment=demo hydra/launcher=slurm hydra.launcher.partition=cpu \
#       model.optimizer.lr=1e-3,2e-3
# Each sweep job becomes one SLURM job (a task of one job array) running trainer.devices tasks, one
# process each, which Lightning's DDP takes its ranks from (trainer=ddp trainer.accelerator=cpu).
# A job that gets SIGTERM, signal_delay_s before its time limit or when it is preempted, is requeued
# by submitit and resumes its own run folder's last.ckpt (docs/cluster.md).
# The launcher is submitit's, with submission and job failures told in one line (gesture/slurm.py).
defaults:
  - submitit_slurm

_target_: hydra_plugins.gesture_slurm.GestureSlurmLauncher
# The settings a cluster asks for: partition, account (and qos), the time limit (minutes), memory (GB).
partition: null
account: null
timeout_min: 2880
mem_gb: 8
nodes: 1
tasks_per_node: ${trainer.devices}
cpus_per_task: 2
gpus_per_node: null
# SIGTERM this many seconds before the time limit, as at a preemption (PreemptMode=REQUEUE, within
# its GraceTime): submitit requeues the job at that signal (SUBMITIT_PREEMPT_SIGNAL, which the
# launcher exports into every job after the lines of `setup`, conf/common/slurm.yaml; submitit's own
# default, USR2, no preemption sends, and a job that stops at SIGTERM on its own ends COMPLETED, not
# requeued). timeout_min must exceed it by more than 60 s (SLURM may signal up to 60 s early).
signal_delay_s: 90
additional_parameters:
  signal: TERM@${hydra.launcher.signal_delay_s}
# Shell lines run in each job before it starts (module load ..., conda activate ...).
setup: []
# How many time-limit requeues a job gets (preemptions do not count).
max_num_timeout: 20
