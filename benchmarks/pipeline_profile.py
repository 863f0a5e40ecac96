"""Benchmark (not a test): where the time of `dvc repro` goes, stage by stage. Runs `dvc repro`
with the given arguments, timestamps each "Running stage" line DVC prints, and prints a table
of the stages that ran (wall time each, in the order they ran, and the peak memory of each:
the anonymous memory of all of the stage's processes together, sampled every 0.2 s from
/proc; memory-mapped frame files read by a stage are page cache, not counted), the total wall
time, and the peak resident set of the largest process (page cache of mapped files
included, as /usr/bin/time -v reports it). The last line is the figures as JSON.

    python benchmarks/pipeline_profile.py                 # the stages whose inputs changed
    python benchmarks/pipeline_profile.py --force         # every stage of the default pipeline
    python benchmarks/pipeline_profile.py evaluate_online # one stage and what it needs

A stage DVC skips (its inputs unchanged) is not in the table.
"""

from __future__ import annotations

import json
import re
import resource
import subprocess
import sys
import threading
import time
from pathlib import Path

STAGE_LINE = re.compile(r"^Running stage '([^']+)'")


def _tree(pid: int) -> list[int]:
    """pid and its descendants, from /proc."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += children.get(p, [])
    return out


def anonymous_mb(pid: int) -> float:
    """The anonymous memory (RssAnon) of a process tree, in MB."""
    total = 0
    for p in _tree(pid):
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("RssAnon:"):
                    total += int(line.split()[1])
        except OSError:
            pass
    return total / 1024


def main() -> int:
    args = sys.argv[1:]
    cmd = ["dvc", "repro", *args]
    print("$", " ".join(cmd), flush=True)
    t0 = time.perf_counter()
    starts: list[tuple[str, float]] = []
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    peaks: dict[str, float] = {}
    done = threading.Event()

    def sample():
        while not done.wait(0.2):
            if starts:
                name = starts[-1][0]
                peaks[name] = max(peaks.get(name, 0.0), anonymous_mb(proc.pid))

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    for line in proc.stdout:
        sys.stdout.write(line)
        m = STAGE_LINE.match(line)
        if m:
            starts.append((m.group(1), time.perf_counter()))
    rc = proc.wait()
    done.set()
    sampler.join()
    end = time.perf_counter()
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    stages = {}
    for (name, start), nxt in zip(starts, [s for _, s in starts[1:]] + [end]):
        stages[name] = round(nxt - start, 1)
    print(f"\n{'stage':<22} {'wall':>8} {'peak anon MB':>13}")
    for name, sec in stages.items():
        print(f"{name:<22} {int(sec // 60):>4}:{sec % 60:04.1f} {peaks.get(name, 0.0):>13.0f}")
    total = end - t0
    print(f"{'total':<22} {int(total // 60):>4}:{total % 60:04.1f}   peak RSS of the largest process {peak_mb:.0f} MB"
          f"{'' if rc == 0 else f'   (dvc repro exited {rc})'}")
    print(json.dumps({"stages_s": stages, "stages_peak_anon_mb": {k: round(v) for k, v in peaks.items()},
                      "total_s": round(total, 1), "peak_rss_mb": round(peak_mb), "exit": rc}))
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
