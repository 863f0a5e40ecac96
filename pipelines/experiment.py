"""Hydra entry point: one experiment (train, offline evaluation, closed-loop success) per composed config.

    python pipelines/experiment.py -m method=ehil,bc seed=0,1,2
"""

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from ehil.ablation import run_experiment


@hydra.main(config_path="../conf", config_name="config", version_base=None)
def main(cfg: DictConfig) -> float:
    metrics = run_experiment(cfg, Path(HydraConfig.get().runtime.output_dir))
    online = metrics["online"]["success"][str(cfg.method.name)]["overall"]
    return online["rate"]  # what a sweeper would optimise: closed-loop success


if __name__ == "__main__":
    main()
