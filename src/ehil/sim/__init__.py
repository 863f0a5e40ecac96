"""The pouring world: container geometry, lumped pouring physics, the simulated
teleoperator and the camera picture (see docs/world.md)."""
