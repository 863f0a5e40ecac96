"""Benchmark (not a test): training in channels_last memory format against torch's default
(contiguous NCHW), network by network, on this machine's CPUs (issue 14: "channels_last trained
1.37x faster but crashed in backward in 2 of 3 runs").

Each network of the profile (F1, F2, BC and the fill network, at the profile's training input
and batch) is built twice from the same seed, once in each format, and both take the same
``--steps`` Adam steps on the same random batches. Each run is a child process of its own, so a
crash (a signal in a native kernel) is counted, not fatal to the benchmark.
It prints, per network and format, images per second and whether the run finished, and the
largest difference between the two formats' losses over the steps (the kernels sum in another
order, so small, not zero). The last line is the figures as JSON.

    python benchmarks/channels_last.py [--profile default] [--steps 30] [--runs 3]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time

import torch

from ehil.config import compose, to_dict
from ehil.models import io

KINDS = ("phase", "state", "bc", "fill")


def _train(kind: str, channels_last: bool, profile: str, steps: int, out) -> None:
    """One run in a child process: losses per step and images per second (after two warm-up steps)."""
    cfg = compose([f"profile={profile}"])
    w, h = (cfg.data.target_view.resolution if kind == "fill" else cfg.data.ingest.resolution)
    batch = int(cfg.train.batch_size)
    torch.manual_seed(0)
    net = io.build(kind, to_dict(cfg.model), int(cfg.data.label.n_states))
    fmt = torch.channels_last if channels_last else torch.contiguous_format
    net = net.to(memory_format=fmt)
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    gen = torch.Generator().manual_seed(1)
    losses, t0 = [], None
    for i in range(steps + 2):
        if i == 2:
            t0 = time.perf_counter()
        x = torch.randn(batch, 3, h, w, generator=gen).contiguous(memory_format=fmt)
        if kind in ("phase", "state"):
            y = torch.randint(0, 4, (batch,), generator=gen)
            loss = torch.nn.functional.cross_entropy(net(x), y)
        else:
            y = torch.randn(batch, generator=gen)
            loss = torch.nn.functional.mse_loss(net(x).reshape(-1), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    out.put({"images_per_s": batch * steps / (time.perf_counter() - t0), "losses": losses})


def run_once(kind: str, channels_last: bool, profile: str, steps: int) -> dict:
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_train, args=(kind, channels_last, profile, steps, q))
    p.start()
    p.join()
    if p.exitcode != 0:
        return {"ok": False, "exitcode": p.exitcode}
    return {"ok": True, **q.get()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", default="default")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--kinds", default=",".join(KINDS))
    args = ap.parse_args()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, profile {args.profile}, "
          f"{args.steps} steps, {args.runs} runs per network and format")
    print(f"{'network':<8} {'format':<14} {'finished':>8} {'images/s (median)':>18} {'max |loss diff|':>16}")
    figures = {}
    for kind in args.kinds.split(","):
        res = {fmt: [run_once(kind, fmt == "channels_last", args.profile, args.steps) for _ in range(args.runs)]
               for fmt in ("contiguous", "channels_last")}
        ok = {f: [r for r in rs if r["ok"]] for f, rs in res.items()}
        diff = None
        if ok["contiguous"] and ok["channels_last"]:
            diff = max(abs(a - b) for a, b in zip(ok["contiguous"][0]["losses"], ok["channels_last"][0]["losses"]))
        figures[kind] = {}
        for f, rs in res.items():
            speeds = sorted(r["images_per_s"] for r in ok[f])
            med = speeds[len(speeds) // 2] if speeds else None
            figures[kind][f] = {"finished": len(ok[f]), "runs": len(rs), "images_per_s": med and round(med, 1),
                                "exitcodes": [r["exitcode"] for r in rs if not r["ok"]]}
            print(f"{kind:<8} {f:<14} {len(ok[f]):>4}/{len(rs):<3} {med or float('nan'):>18.0f} "
                  f"{'' if diff is None or f == 'contiguous' else f'{diff:.2e}':>16}")
        figures[kind]["max_loss_diff"] = diff
        if ok["contiguous"] and ok["channels_last"]:
            figures[kind]["speedup"] = round(figures[kind]["channels_last"]["images_per_s"]
                                             / figures[kind]["contiguous"]["images_per_s"], 3)
    print(json.dumps({"torch": torch.__version__, "profile": args.profile, "steps": args.steps, "networks": figures}))


if __name__ == "__main__":
    main()
