"""Data stages: ingest (validation against the episode format of ehil.vocabulary, quarantine,
consolidation), labels, and looking at episodes. Nothing here needs the simulator."""
