"""Configuration: the committed ``params.yaml`` that DVC tracks, and the Hydra
groups in ``conf/`` it is composed from."""

from __future__ import annotations

from pathlib import Path

import yaml
from omegaconf import DictConfig, OmegaConf


def repo_root(start: Path | None = None) -> Path:
    """The project root: the nearest folder above ``start`` (default: cwd) holding dvc.yaml."""
    here = Path(start or Path.cwd()).resolve()
    for p in (here, *here.parents):
        if (p / "dvc.yaml").is_file():
            return p
    return here


def load_params(path: str | Path = "params.yaml", overrides: list[str] | None = None) -> DictConfig:
    """The parameters a stage runs with: ``params.yaml`` plus dotted ``key=value`` overrides."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no parameters file (run from the project root, or compose one from conf/)")
    cfg = OmegaConf.create(yaml.safe_load(path.read_text()))
    if overrides:
        cfg = OmegaConf.merge(cfg, OmegaConf.from_dotlist(list(overrides)))
    return cfg


def compose(overrides: list[str] | None = None, config_dir: str | Path | None = None) -> DictConfig:
    """Compose ``conf/`` with Hydra overrides (``profile=smoke``), as ``dvc exp run`` does."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    config_dir = Path(config_dir or repo_root() / "conf").resolve()
    with initialize_config_dir(config_dir=str(config_dir), version_base=None):
        return hydra_compose(config_name="config", overrides=list(overrides or []))


def paths(cfg) -> dict[str, Path]:
    """Where the stages read and write, from the config's folder keys (one place to look them up)."""
    return {"dataset": Path(cfg.data.ingest.out_dir), "labels": Path(cfg.data.label.out_dir),
            "models": Path(cfg.train.out_dir)}


def to_dict(cfg) -> dict:
    return OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)


def main(argv=None) -> int:
    """Recompose params.yaml from conf/ (what ``dvc exp run`` does before it runs):
    ``python -m ehil.config [overrides...]``, e.g. ``python -m ehil.config profile=smoke``."""
    import argparse

    ap = argparse.ArgumentParser(description=main.__doc__.splitlines()[0])
    ap.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. profile=smoke data.label.n_states=10")
    ap.add_argument("--out", default="params.yaml")
    args = ap.parse_args(argv)
    cfg = to_dict(compose(args.overrides))
    header = "# Composed from conf/ by Hydra (python -m ehil.config, or dvc exp run); tests/test_config.py checks they agree.\n"
    Path(args.out).write_text(header + yaml.safe_dump(cfg, sort_keys=False, default_flow_style=None))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
