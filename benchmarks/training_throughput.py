"""Benchmark (not a test): training throughput (images per second, forward + backward + Adam
step) of each network for each profile, on this machine's CPUs; optionally the wall time of
the whole default pipeline (`--pipeline`: `dvc repro --force` in a scratch clone).

    python benchmarks/training_throughput.py [--steps 10] [--profiles smoke,default,paper] [--pipeline]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

import torch

from ehil.config import compose, repo_root, to_dict
from ehil.models import io


def throughput(net, batch: int, shape, steps: int, target: str) -> float:
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    x = torch.randn(batch, *shape)
    y = torch.randint(0, 4, (batch,)) if target == "class" else torch.randn(batch)
    loss_fn = torch.nn.functional.cross_entropy if target == "class" else torch.nn.functional.mse_loss
    net.train()
    for i in range(steps + 2):  # two warm-up steps
        if i == 2:
            t0 = time.perf_counter()
        loss = loss_fn(net(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return batch * steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--profiles", default="smoke,default,paper")
    ap.add_argument("--pipeline", action="store_true", help="also time `dvc repro --force` of the default profile")
    args = ap.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(f"{'profile':<8} {'network':<8} {'input':>9} {'batch':>5} {'images/s':>9}")
    for profile in args.profiles.split(","):
        cfg = compose([f"profile={profile}"])
        w, h = cfg.data.ingest.resolution
        batch = int(cfg.train.batch_size)
        model = to_dict(cfg.model)
        n = int(cfg.data.label.n_states)
        for kind in ("phase", "state", "bc"):
            net = io.build(kind, model, n)
            ips = throughput(net, batch, (3, h, w), max(2, args.steps // (8 if profile == "paper" else 1)),
                             "class" if kind != "bc" else "reg")
            print(f"{profile:<8} {kind:<8} {f'{w}x{h}':>9} {batch:>5} {ips:>9.0f}")
        state = io.build("state", model, n)
        action = io.build("action", model, n, in_features=state.embed_features)
        ips = throughput(action, batch, (state.embed_features,), 200, "reg")
        print(f"{profile:<8} {'action':<8} {'f(.)':>9} {batch:>5} {ips:>9.0f}")
    if args.pipeline:
        with tempfile.TemporaryDirectory() as tmp:
            subprocess.run(["git", "clone", "-q", str(repo_root()), tmp], check=True)
            env = {**os.environ, "MLFLOW_TRACKING_URI": f"sqlite:///{tmp}/mlflow.db",
                   "PATH": f"{os.path.dirname(sys.executable)}{os.pathsep}{os.environ['PATH']}"}
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "dvc", "repro", "--force"], cwd=tmp, env=env, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            print(f"default pipeline (dvc repro --force, fresh clone): {time.perf_counter() - t0:.0f} s")
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
