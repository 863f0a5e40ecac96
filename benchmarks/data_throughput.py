"""Benchmark (not a test): world frames per second (physics + rendering, and with video
writing) and ingest frames per second. Prints a table; figures go in the README.

    python benchmarks/data_throughput.py [--episodes 6]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from ehil.data.ingest import ingest
from ehil.sim.record import plan_demonstrations, record_demonstration, run_teleop
from ehil.sim.world import PouringWorld


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=6)
    args = ap.parse_args()
    specs = plan_demonstrations(0, [1, 3, 9, 12, 17, 18], 1, [], 0, 3)[: args.episodes]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for res in ((320, 240), (640, 480)):
            t0 = time.perf_counter()
            n = sum(1 for spec in specs for _ in run_teleop(PouringWorld(resolution=res), spec))
            rows.append((f"world step + render {res[0]}x{res[1]}", n, n / (time.perf_counter() - t0)))
            out = Path(tmp) / f"eps{res[0]}"
            t0 = time.perf_counter()
            n = sum(record_demonstration(spec, out, res)["frames"] for spec in specs)
            rows.append((f"world + mp4 writing {res[0]}x{res[1]}", n, n / (time.perf_counter() - t0)))
        t0 = time.perf_counter()
        n = sum(1 for spec in specs for _ in run_teleop(PouringWorld(render=False), spec))
        rows.append(("world physics only", n, n / (time.perf_counter() - t0)))
        for src, res, workers in (("eps320", (128, 96), 1), ("eps320", (128, 96), 2), ("eps640", (640, 480), 2)):
            t0 = time.perf_counter()
            r = ingest(Path(tmp) / src, Path(tmp) / f"ds_{src}_{workers}", res, workers=workers, progress=False)
            rows.append((f"ingest {src[3:]}p video -> {res[0]}x{res[1]}, {workers} worker(s)", r.frames,
                         r.frames / (time.perf_counter() - t0)))
    print(f"{'what':<48} {'frames':>7} {'frames/s':>9}")
    for what, n, fps in rows:
        print(f"{what:<48} {n:>7} {fps:>9.0f}")


if __name__ == "__main__":
    main()
