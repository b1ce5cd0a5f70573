# Sweeps of python -m train (or python -m datagen) on SLURM with hydra-submitit-launcher, one
# SLURM array task per sweep point (docs/scale-out.md):
#   python -m train -m hydra/launcher=slurm hydra.launcher.partition=gpu \
#       data.path=/shared/rig.h5 model=cnn1d,resnet1d seed=0,1,2
# Each job is one process with one GPU; override any field below on the command line
# (hydra.launcher.timeout_min=240 ...). Multi-GPU jobs: sbatch + srun torchrun (docs/scale-out.md).
defaults:
  - submitit_slurm

timeout_min: 120
nodes: 1
tasks_per_node: 1       # one process per job: more tasks are refused (train.distributed.setup)
cpus_per_task: 8
gpus_per_node: 1        # a job trains on one GPU; several GPUs: sbatch + srun torchrun
mem_gb: 32
partition: null
account: null
signal_delay_s: 120     # SIGUSR2 this long before the time limit...
max_num_timeout: 2      # ...and the job is requeued (up to twice); trainer.resume picks up last.pt
array_parallelism: 64   # sweep points running at once
setup: []               # shell lines run before the job, e.g. ["source /shared/gearsim/.venv/bin/activate"]
