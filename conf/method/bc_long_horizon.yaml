# The paper's BC at its honest best (issue 36): the same network and training, on the tilt 1 s ahead
# instead of 0.4 s (laboratory.bc_long_horizon.horizon_s), which the robot heads for at the pace that
# reaches it then. Trained by the laboratory's stage train_bc_long_horizon (docs/baselines.md).
name: bc_long_horizon
algorithm: bc
network: bc_long_horizon
