"""Configuration: the committed ``params.yaml`` that DVC tracks, and the Hydra
groups in ``conf/`` it is composed from."""

from __future__ import annotations

import sys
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
    """The parameters a stage runs with: ``params.yaml`` plus overrides in Hydra's grammar, with
    Hydra's meaning (what ``dvc exp run -S`` does to the composed file): ``key=value`` changes a key
    that exists, ``+key=value`` adds one that does not, ``++key=value`` sets either way and
    ``~key`` deletes one (``~key=value`` only where it holds that value)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no parameters file (run from the project root, or compose one from conf/)")
    cfg = OmegaConf.create(yaml.safe_load(path.read_text()))
    if overrides:
        apply_overrides(cfg, overrides, source=str(path))
    return cfg


_ABSENT = object()


def apply_overrides(cfg: DictConfig, overrides: list[str], source: str = "the config") -> DictConfig:
    """Apply Hydra overrides to ``cfg`` in place; a bad one is a ValueError naming it and ``source``.
    Hydra's own parser reads them, so a value means here what it means to Hydra and DVC."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    try:
        parsed = OverridesParser.create().parse_overrides(list(overrides))
    except HydraException as e:
        raise ValueError(f"overrides of {source}: {e}") from None
    for o in parsed:
        key, line = o.key_or_group, o.input_line
        if o.is_sweep_override():
            raise ValueError(f"{line}: a sweep; a stage runs one config (sweep with `dvc exp run --queue -S`)")
        if o.package is not None:
            raise ValueError(f"{line}: a package (@) names a config group's place; {source} has no groups")
        held = OmegaConf.select(cfg, key, default=_ABSENT, throw_on_missing=False)
        if o.is_delete():
            if held is _ABSENT:
                raise ValueError(f"{line}: {source} has no key {key} to delete")
            if o.value() is not None and held != o.value():
                raise ValueError(f"{line}: {key} is {held!r} in {source}, not {o.value()!r}; nothing deleted")
            parent, _, leaf = key.rpartition(".")
            (OmegaConf.select(cfg, parent) if parent else cfg).pop(leaf)
        elif o.is_add() and held is not _ABSENT:
            raise ValueError(f"{line}: {key} is already in {source} (change it with {key}=..., or ++{key}=...)")
        elif not (o.is_add() or o.is_force_add()) and held is _ABSENT:
            raise ValueError(f"{line}: {source} has no key {key} (add one with +{line})")
        elif isinstance(held, DictConfig) and not isinstance(o.value(), dict) and not o.is_force_add():
            raise ValueError(f"{line}: {key} is a mapping in {source}, and this would replace it with "
                             f"{o.value()!r}; a config group is chosen in conf/ (`dvc exp run -S {line}`, or "
                             f"`python -m ehil.config {line}` to write params.yaml)")
        else:
            OmegaConf.update(cfg, key, o.value(), merge=True, force_add=True)
    return cfg


def compose(overrides: list[str] | None = None, config_dir: str | Path | None = None,
            config_name: str = "config") -> DictConfig:
    """Compose ``conf/<config_name>.yaml`` with Hydra overrides, as ``dvc exp run`` does
    (``profile=smoke`` or ``config_name="smoke"``: the same config)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    config_dir = Path(config_dir or repo_root() / "conf").resolve()
    with initialize_config_dir(config_dir=str(config_dir), version_base=None):
        return hydra_compose(config_name=config_name, overrides=list(overrides or []))


def paths(cfg) -> dict[str, Path]:
    """Where the stages read and write, from the config's folder keys (one place to look them up)."""
    return {"dataset": Path(cfg.data.ingest.out_dir), "labels": Path(cfg.data.label.out_dir),
            "models": Path(cfg.train.out_dir)}


def to_dict(cfg) -> dict:
    return OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)


PROFILES = {"default": "config", "smoke": "smoke", "paper": "paper"}  # profile -> the config in conf/


def dvc_config_name(root: Path | None = None) -> str:
    """The config `dvc exp run` composes params.yaml from: ``hydra.config_name`` of .dvc/config
    (and .dvc/config.local, where ``--profile`` writes it)."""
    from dvc.config import Config

    return str(Config(dvc_dir=str((root or repo_root()) / ".dvc"))["hydra"].get("config_name", "config"))


def main(argv=None) -> int:
    """Recompose params.yaml from conf/ as ``dvc exp run`` does, byte for byte (DVC's own
    composer and YAML writer, from the config it would compose): ``python -m ehil.config
    [--profile smoke] [overrides...]``. ``--profile`` names the profile's config in
    .dvc/config.local, so every later ``dvc exp run -S key=value`` composes it too."""
    import argparse
    import subprocess

    from dvc.utils.hydra import compose_and_dump

    ap = argparse.ArgumentParser(description=main.__doc__.splitlines()[0])
    ap.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. data.label.n_states=10")
    ap.add_argument("--profile", choices=sorted(PROFILES), default=None,
                    help="the profile dvc exp run composes from now on (default: the one .dvc/config names)")
    ap.add_argument("--out", default="params.yaml")
    args = ap.parse_args(argv)
    root = repo_root()
    if any(o.split("=")[0].lstrip("+~") == "profile" for o in args.overrides):
        print("error: choose the profile with --profile (profile=... as an override lasts one composition: "
              "the next `dvc exp run -S key=value` would compose the default profile again)", file=sys.stderr)
        return 2
    if args.profile is not None:
        subprocess.run([sys.executable, "-m", "dvc", "config", "--local", "hydra.config_name", PROFILES[args.profile]],
                       cwd=root, check=True)
    name = dvc_config_name(root)
    compose_and_dump(args.out, str(root / "conf"), None, name, str(root), list(args.overrides))
    print(f"wrote {args.out} from conf/{name}.yaml{' with ' + ' '.join(args.overrides) if args.overrides else ''}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
