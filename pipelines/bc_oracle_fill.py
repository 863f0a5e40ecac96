"""The laboratory's stage `bc_oracle_fill` (research/dvc.yaml, issue 36): BC's own oracle rung. The
paper's BC trained on frames that carry the target's recorded fill in a gauge, then run on the
success suite's trials with the world's true fill in each frame's gauge
(``ehil.evaluation.bc_oracle``), beside the paper's BC and BC at its honest best on the same
trials (stage baselines). How much of BC's gap is perception. A diagnosis: nothing is exported."""

import sys
from pathlib import Path

from ehil.config import load_params, paths, to_dict
from ehil.evaluation.bc_oracle import RUNG, beside, run_oracle, train_oracle
from ehil.evaluation.online import plan_trials
from ehil.sim.world import PhysicsConfig
from ehil.tracking import publish


def main(argv=None) -> None:
    cfg = load_params(overrides=list(sys.argv[1:] if argv is None else argv))
    p, o = paths(cfg), cfg.laboratory.bc_oracle_fill
    out = Path(o.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trainer, model_file = train_oracle(cfg, out / "models", float(o.horizon_s))
    trials = plan_trials(cfg.evaluate, int(cfg.data.label.n_states), suites=("success",), methods=("bc",))
    records, traces = run_oracle(cfg, out / "models", p["labels"], trials)
    records.to_csv(out / "trials.csv", index=False)
    traces.to_parquet(out / "traces.parquet", index=False)
    limit = float(PhysicsConfig(**to_dict(cfg.world.physics)).time_limit_s)
    summary = {**beside(records, traces, o.beside_dir, list(o.beside), limit),
               "training": {**{k: float(v) for k, v in trainer.callback_metrics.items()},
                            "epochs": int(trainer.current_epoch)}}
    publish(RUNG, cfg, summary, metrics_name=RUNG, metrics_artifact=f"{RUNG}_metrics.json",
            headline=("trials", "success.*.overall.rate", "training.val_loss"),
            artifacts=[out / "trials.csv", (model_file, "model")])
    for row in summary["against"][o.beside[0]]:
        print(row)


if __name__ == "__main__":
    main()
