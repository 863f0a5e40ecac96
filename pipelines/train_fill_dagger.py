"""DVC stages `train_fill_dagger@1` to `@4`: the fill network after a round of data aggregation.
Round 1 trains train_fill's network on the demonstrations' frames and on the frames its preset
visited in the world (stage aggregate_fill@1); each later round trains the round before's network
on the demonstrations and every round's frames (DAgger keeps them all).
``python pipelines/train_fill_dagger.py [fill_dagger|...|fill_dagger5] [overrides...]``."""

import sys

from ehil.training.cli import run_stage

NETWORKS = ("fill_dagger", "fill_dagger2", "fill_dagger3", "fill_dagger4", "fill_dagger5")  # a round's network: models/<network>

if __name__ == "__main__":
    argv = sys.argv[1:]
    network = argv.pop(0) if argv and argv[0] in NETWORKS else NETWORKS[0]
    run_stage(f"train_{network}", argv)
