# Data-parallel training on several GPUs (devices) and machines (num_nodes):
#   python pipelines/train_phase.py trainer=ddp trainer.devices=4 trainer.num_nodes=2
# (on a SLURM cluster, launch through the submitit launcher; see README).
defaults:
  - default
accelerator: auto
devices: -1
strategy: ddp
sync_batchnorm: true
