# Settings of gesture/slurm.py, the SLURM launcher's checks and its jobs' signal handling
# (hydra/launcher=slurm; docs/cluster.md).
# The signal at which submitit requeues a job (SUBMITIT_PREEMPT_SIGNAL, exported into every job
# whatever hydra.launcher.setup holds): SIGTERM, what a preemption and `--signal=TERM@...` send.
preempt_signal: TERM
# SLURM sends a job's `--signal` up to this many seconds earlier than asked (sbatch(1)): a time limit
# must exceed hydra.launcher.signal_delay_s plus this.
early_signal_s: 60
# Seconds `scontrol show job` may take in a job's SIGTERM handler (then the job is taken as not cancelled).
scontrol_timeout_s: 10
# A pending job whose squeue reason is one of these never starts (the request exceeds what the
# partition or its nodes have): the sweep cancels its jobs and stops in one line, exit 2.
never_starting_reasons:
  - PartitionConfig
  - PartitionNodeLimit
  - PartitionTimeLimit
  - BadConstraints
  - ReqNodeNotAvail
  - InvalidAccount
  - InvalidQOS
# Seconds between two looks at the sweep's pending jobs (squeue), and how long squeue may take.
pending_poll_s: 5
squeue_timeout_s: 30
