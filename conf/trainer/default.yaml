# Arguments of lightning.Trainer (max_epochs comes from train.epochs per hierarchy).
_target_: lightning.Trainer
accelerator: cpu
devices: 1
num_nodes: 1
strategy: auto
precision: 32-true
deterministic: false
log_every_n_steps: 20
num_sanity_val_steps: 0
enable_progress_bar: true
enable_model_summary: false
