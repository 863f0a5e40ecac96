"""Benchmark (not a test): latency of one control step (camera frame in, omega/theta out:
preprocessing, the bundle's ONNX networks in ONNX Runtime on one thread, and the method's control
code) for every method the registry knows, the laboratory's baselines included
(``known_methods(laboratory=True)``: bc_long_horizon, BC's network; act, the ACT-style policy with
its temporal ensembling), per profile, on one CPU core. Networks are untrained (random weights): the cost does not
depend on the weights. The last line is the figures as JSON.

    python benchmarks/control_latency.py [--steps 300] [--profiles default,paper]

At 25 Hz a step must fit in 40 ms.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import onnxruntime
import torch

from ehil.config import compose, to_dict
from ehil.deploy.export import write_bundle
from ehil.deploy.runtime import Runtime
from ehil.models import io
from ehil.policy.constraints import SafetyLimits
from ehil.policy.methods import FILL_NETWORKS, known_methods
from ehil.training.stages import act_model_cfg

METHODS = tuple(known_methods(laboratory=True))  # the paper's, every preset and the laboratory's baselines
STATS = {"n_states": 8, "omega_bounds_per_state": {str(s): [-1.0, 1.0] for s in range(10)},
         "theta_bounds_per_phase": {str(c): [0.0, 1.5] for c in range(4)}, "omega_approach": 0.5, "omega_leave": -0.6}


def bundle_for(profile: str, out: Path) -> tuple[Path, tuple[int, int], tuple[int, int]]:
    cfg = compose([f"profile={profile}"])
    model_cfg = to_dict(cfg.model)
    n = int(cfg.data.label.n_states)
    state = io.build("state", model_cfg, n)
    v = cfg.data.target_view
    view = {"name": "target", "box": list(v.box), "resize": list(v.resolution)}
    for kind, net, extra in (("phase", io.build("phase", model_cfg, n), {}), ("state", state, {}),
                             ("action", io.build("action", model_cfg, n, state.embed_features), {"output_scale": 0.1}),
                             ("bc", io.build("bc", model_cfg, n), {"output_scale": 1.0, "horizon_s": 0.4}),
                             ("bc_long_horizon", io.build("bc", model_cfg, n), {"output_scale": 1.0, "horizon_s": 1.0}),
                             ("state_target", io.build("state", model_cfg, n), {"view": view}),
                             *((kind, io.build("fill", model_cfg, n),
                                {"view": view})
                               for kind in FILL_NETWORKS)):
        arch = ("state" if kind == "state_target" else "fill" if kind.startswith("fill") else
                "bc" if kind.startswith("bc") else kind)  # its architecture
        io.save(out / "models" / kind / "model.pt", net, arch, model_cfg, n, **extra)
    a = cfg.laboratory.act
    io.save(out / "models" / "act" / "model.pt", io.build("act", act_model_cfg(cfg), n), "act", act_model_cfg(cfg), n,
            output_scale=1.0, chunk=int(a.network.chunk), ensemble_m=float(a.ensemble_m), lead=int(a.lead))
    write_bundle(out / "bundle", out / "models", SafetyLimits.from_stats(STATS, alpha_max=3.5), 0.2,
                 cfg.data.ingest.resolution, methods=METHODS,
                 demonstrators={"retreat_fill": 0.93, "overshoot": 0.03, "episodes": 1})
    return out / "bundle", tuple(cfg.data.ingest.resolution), tuple(cfg.world.resolution)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--profiles", default="default,paper")
    args = ap.parse_args()
    torch.set_num_threads(1)  # one core, as a robot's control process would get (the runtime's ONNX Runtime: 1 thread)
    print(f"onnxruntime {onnxruntime.__version__}, 1 thread; latency of Runtime.step(frame) per control step")
    mw = max(map(len, METHODS))
    print(f"{'profile':<8} {'method':<{mw}} {'camera':>9} {'network':>9} {'median ms':>10} {'p99 ms':>8} {'steps':>6}")
    rng = np.random.default_rng(0)
    figures = {}
    for profile in args.profiles.split(","):
        with tempfile.TemporaryDirectory() as tmp:
            path, (w, h), (cw, ch) = bundle_for(profile, Path(tmp))
            frames = rng.integers(0, 255, (16, ch, cw, 3), dtype=np.uint8)
            steps = args.steps if profile != "paper" else max(20, args.steps // 10)
            for method in METHODS:
                rt = Runtime.load(path, method)
                rt.reset()
                for i in range(5):  # warm-up
                    rt.step(frames[i % 16])
                times = []
                for i in range(steps):
                    t0 = time.perf_counter()
                    rt.step(frames[i % 16])
                    times.append(1e3 * (time.perf_counter() - t0))
                print(f"{profile:<8} {method:<{mw}} {cw:>4}x{ch:<4} {w:>4}x{h:<4} {np.median(times):>10.2f} "
                      f"{np.percentile(times, 99):>8.2f} {steps:>6}")
                figures[f"{profile}_{method}"] = {"median_ms": round(float(np.median(times)), 3),
                                                  "p99_ms": round(float(np.percentile(times, 99)), 3), "steps": steps}
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
