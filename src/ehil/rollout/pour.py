"""Pour with a deployment bundle in the pouring world and write an annotated video.

    python -m ehil.rollout.pour --bundle bundle --scene 28 --goal-ml 90 --out pour.mp4
    python -m ehil.rollout.pour --bundle bundle --scene 21 --method bc --out bc.mp4

Prints the outcome (success, final volume, spill by cause) and the states the controller
went through; ``--trace trace.csv`` also writes every decision with its rules.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ehil.deploy.bundle import BundleError
from ehil.deploy.runtime import Runtime
from ehil.rollout.trial import Trial, run_trial, write_trial_video
from ehil.vocabulary import CAMERA_RESOLUTION


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m ehil.rollout.pour", description=__doc__.splitlines()[0])
    ap.add_argument("--bundle", default="bundle", help="deployment bundle directory (dvc repro export)")
    ap.add_argument("--scene", type=int, required=True, help="scene 1-34 (src/ehil/vocabulary/scenes.yaml)")
    ap.add_argument("--goal-ml", type=float, default=None, help="pour this much instead of filling up (EHIL)")
    ap.add_argument("--initial-ml", type=float, default=0.0, help="drink already in the target")
    ap.add_argument("--method", default="ehil", help="one of the bundle's methods (its manifest's 'methods')")
    ap.add_argument("--lambda", dest="lam", type=float, default=None, help="override the bundle's lambda")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resolution", type=int, nargs=2, default=CAMERA_RESOLUTION, metavar=("W", "H"))
    ap.add_argument("--out", type=Path, default=None, help="annotated video (.mp4)")
    ap.add_argument("--trace", type=Path, default=None, help="every decision as CSV")
    args = ap.parse_args(argv)


    try:
        runtime = Runtime.load(args.bundle, args.method, args.lam)
    except (BundleError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    trial = Trial("pour", "cli", args.scene, args.seed, args.method, initial_fill_ml=args.initial_ml,
                  goal_ml=args.goal_ml)
    try:
        res = run_trial(runtime, trial, resolution=tuple(args.resolution), keep_frames=args.out is not None)
    except ValueError as e:  # e.g. a goal volume above the container's capacity
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        write_trial_video(res.frames, res.trace, res.record, args.out)
    if args.trace:
        res.trace.to_csv(args.trace, index=False)
    rec = res.record
    keys = ("success", "final_ml", "capacity_ml", "goal_ml", "s_goal", "spilled_ml", "failure_causes", "duration_s",
            "states_visited")
    print(json.dumps({k: rec[k] for k in keys}, indent=2, default=str))
    return 0 if rec["success"] else 1


if __name__ == "__main__":
    sys.exit(main())
