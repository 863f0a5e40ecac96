"""The pouring world: container geometry, lumped pouring physics, the simulated
teleoperator and the camera picture (see shared/design/world.md)."""
