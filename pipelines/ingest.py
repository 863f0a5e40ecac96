"""DVC stages `ingest` and `ingest_<view>`: validate a folder of episodes and consolidate the
good ones, as whole frames (``python pipelines/ingest.py``) or as one view of them
(``python pipelines/ingest.py target_view``: the box and resolution of ``data.target_view``)."""

import json
import sys
from pathlib import Path

from ehil.config import load_params
from ehil.data.ingest import IngestError, ingest
from ehil.tracking import digest_files, publish


def main() -> None:
    view = sys.argv[1] if len(sys.argv) > 1 else None
    cfg = load_params()
    p = cfg.data.ingest
    v = cfg.data[view] if view else p
    stage = f"ingest_{view}" if view else "ingest"
    try:
        result = ingest(p.input_dir, v.out_dir, v.resolution, p.fps, p.min_good_episodes, p.workers,
                        box=v.box if view else None)
    except IngestError as e:
        sys.exit(f"{stage}: {e}")
    out = Path(v.out_dir)
    publish(stage, cfg, result.metrics,
            data_hash=digest_files([out / "index.parquet", out / "episodes.json", out / "frames.npy"]),
            artifacts=[out / "report.md", out / "quarantine.json"])
    print(json.dumps(result.metrics, indent=2))


if __name__ == "__main__":
    main()
