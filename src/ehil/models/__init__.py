"""The networks: the shared residual feature extractor, the three EHIL hierarchies and the BC baseline."""

from ehil.models.networks import BCNet, FeatureTrunk, PhaseNet, StateNet, ActionNet, build_trunk

__all__ = ["ActionNet", "BCNet", "FeatureTrunk", "PhaseNet", "StateNet", "build_trunk"]
