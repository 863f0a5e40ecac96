"""ehil: Explainable Hierarchical Imitation Learning for robotic drink pouring (docs/architecture.md: the layers)."""

from ehil import cpu_dispatch

# Before anything imports numpy or OpenCV: their kernels at one instruction set, so that a stage's
# data and frames are the same bytes on every x86-64 machine with AVX2 (ehil.cpu_dispatch says which).
cpu_dispatch.pin()

from ehil.quiet import quiet  # noqa: E402 - after the pin

quiet()
