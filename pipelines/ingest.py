"""DVC stage `ingest`: validate a folder of episodes and consolidate the good ones."""

import json
import sys
from pathlib import Path

from ehil.config import load_params
from ehil.data.ingest import IngestError, ingest
from ehil.tracking import digest_files, publish


def main() -> None:
    cfg = load_params()
    p = cfg.data.ingest
    try:
        result = ingest(p.input_dir, p.out_dir, p.resolution, p.fps, p.min_good_episodes, p.workers)
    except IngestError as e:
        sys.exit(f"ingest: {e}")
    out = Path(p.out_dir)
    publish("ingest", cfg, result.metrics,
            data_hash=digest_files([out / "index.parquet", out / "episodes.json", out / "frames.npy"]),
            scalars={k: v for k, v in result.metrics.items() if isinstance(v, (int, float))},
            artifacts=[out / "report.md", out / "quarantine.json"])
    print(json.dumps(result.metrics, indent=2))


if __name__ == "__main__":
    main()
