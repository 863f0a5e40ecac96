"""The networks: the shared residual feature extractor, the three EHIL hierarchies and the BC baseline."""

from ehil.models.networks import ActionNet, BCNet, FeatureTrunk, PhaseNet, StateNet

__all__ = ["ActionNet", "BCNet", "FeatureTrunk", "PhaseNet", "StateNet"]
