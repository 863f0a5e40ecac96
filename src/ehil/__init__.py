"""ehil: Explainable Hierarchical Imitation Learning for robotic drink pouring (docs/architecture.md: the layers)."""
