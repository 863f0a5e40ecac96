"""Benchmark (not a test): where the time of a closed-loop trial goes (stage evaluate_online's
unit of work, and the rounds' rollouts'), part by part, on one core: the world's physics, its
rendering of the camera frame, the runtime's preprocessing (resize, crop of the views), the
bundle's ONNX networks in ONNX Runtime (one thread each, as evaluate_online's workers run
them), the method's decision (B(.), M(.), Algorithm 2 and a variant's rules), and the rest
(the trial's record and trace); and, apart, the annotated H.264 video that evaluate_online
writes of a suite's first trial per method (``evaluate.videos_per_suite``), timed on the first
trial. Runs the first trials of the success suite's plan (the same scenes and world seeds as
evaluate_online, spread over its scenes) with the trained bundle of stage export. Prints a
table per method (ms per step and share of the trial) and what evaluate_online's planned
trials cost at those methods' mean rate; the last line is the figures as JSON.

    python benchmarks/trial_profile.py [--trials 8] [--methods ehil,bc,ehil_fill_stream_tilt]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import ehil.deploy.runtime as runtime_module
from ehil.config import load_params, to_dict
from ehil.deploy.bundle import load_bundle
from ehil.deploy.runtime import Runtime
from ehil.evaluation.online import plan_trials
from ehil.rollout.trial import run_trial, write_trial_video
from ehil.sim.render import Renderer
from ehil.sim.world import PhysicsConfig, PouringWorld

PARTS = ("physics", "render", "preprocess", "inference", "decide", "rest")


class Clock:
    """Seconds spent in each patched callable (a call inside another patched one counts in both)."""

    def __init__(self):
        self.spent = defaultdict(float)

    def wrap(self, part: str, fn):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.spent[part] += time.perf_counter() - t0

        return timed


def profile_method(bundle, method: str, trials, physics, resolution) -> dict:
    clock = Clock()
    rt = Runtime(bundle, method)
    patches = [(Renderer, "render", "render"), (PouringWorld, "step", "world"), (PouringWorld, "reset", "world"),
               (runtime_module, "preprocess", "preprocess"), (runtime_module, "crop_view", "preprocess")]
    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
    try:
        for owner, name, part in patches:
            setattr(owner, name, clock.wrap(part, getattr(owner, name)))
        rt.method.infer = clock.wrap("inference", rt.method.infer)  # this instance only
        rt.method.decide = clock.wrap("decide", rt.method.decide)
        steps, t0 = 0, time.perf_counter()
        for t in trials:
            steps += len(run_trial(rt, t, physics, resolution).trace)
        total = time.perf_counter() - t0
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)
        del rt.method.infer, rt.method.decide
    first = run_trial(rt, trials[0], physics, resolution, keep_frames=True)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        write_trial_video(first.frames, first.trace, first.record, Path(tmp) / "trial.mp4")
        video_s = time.perf_counter() - t0
    s = clock.spent
    parts = {"physics": s["world"] - s["render"], "render": s["render"], "preprocess": s["preprocess"],
             "inference": s["inference"], "decide": s["decide"]}
    parts["rest"] = total - sum(parts.values())
    return {"trials": len(trials), "steps": steps, "s_per_trial": total / len(trials),
            "ms_per_step": {k: 1e3 * v / steps for k, v in parts.items()},
            "share": {k: v / total for k, v in parts.items()},
            "video_s": video_s, "video_frames": len(first.frames)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=8, help="trials per method, the success suite's first ones")
    ap.add_argument("--methods", default="ehil,bc,ehil_fill_stream_tilt")
    args = ap.parse_args(argv)
    cfg = load_params()
    bundle_dir = Path(cfg.deploy.bundle_dir)
    if not (bundle_dir / "manifest.json").is_file():
        raise SystemExit(f"{bundle_dir}/manifest.json: no bundle (run `dvc repro export` first)")
    methods = args.methods.split(",")
    bundle = load_bundle(bundle_dir, methods=methods)
    physics = PhysicsConfig(**to_dict(cfg.world.physics))
    n_states = int(cfg.data.label.n_states)
    suite = plan_trials(cfg.evaluate, n_states, suites=("success",), methods=tuple(methods))
    out = {}
    for m in methods:
        mine = [t for t in suite if t.method == m]
        step = max(len(mine) // args.trials, 1)  # spread over the suite's scenes
        out[m] = profile_method(bundle, m, mine[::step][:args.trials], physics, cfg.world.resolution)
    print(f"{'method':24} {'s/trial':>7} {'steps':>6} " + " ".join(f"{p:>11}" for p in PARTS)
          + f" {'video':>6}   (ms per step and share of the trial; the video's s)")
    for m, r in out.items():
        cells = " ".join(f"{r['ms_per_step'][p]:5.2f} {100 * r['share'][p]:3.0f}%" for p in PARTS)
        print(f"{m:24} {r['s_per_trial']:7.2f} {r['steps'] / r['trials']:6.0f} {cells} {r['video_s']:6.2f}")
    planned = plan_trials(cfg.evaluate, n_states, methods=tuple(cfg.deploy.methods))
    workers = int(cfg.evaluate.workers)
    print(f"evaluate_online plans {len(planned)} trials of {len(cfg.deploy.methods)} methods on {workers} workers; "
          f"at these methods' mean rate that is about "
          f"{len(planned) * sum(r['s_per_trial'] for r in out.values()) / len(out) / workers / 60:.0f} min")
    print(json.dumps({"methods": out, "evaluate_online_trials": len(planned), "workers": workers}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
