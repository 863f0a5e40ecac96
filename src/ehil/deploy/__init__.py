"""Online deployment (paper Section II-D): transition determination B(.), safety
constraints M(.), Algorithm 2's controller, the runtime that steps on camera frames,
and the deployment bundle."""
