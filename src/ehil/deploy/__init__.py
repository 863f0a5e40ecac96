"""Deployment (paper Section II-D): the bundle a robot loads (the networks as ONNX models and a
checked, optionally signed manifest: ``bundle``), how it is written (``export``) and the
runtime that steps a method of it on camera frames (``runtime``: numpy, OpenCV, ONNX Runtime)."""
