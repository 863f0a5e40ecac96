"""Data stages: the episode format and its validator, ingest, labels, and looking at episodes."""
