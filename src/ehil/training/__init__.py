"""Training in Lightning: the data module, the modules for each hierarchy, and the stage drivers."""
