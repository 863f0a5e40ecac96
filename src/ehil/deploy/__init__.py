"""Deployment (paper Section II-D): the bundle a robot loads (the networks as torch.export
programs and a checked manifest) and the runtime that steps a method of it on camera frames."""
