"""DVC stage `world_failure_modes`: provoke each way a pour can fail in the pouring world and draw
it (plots/world_failure_modes.png, a contact sheet), with the world's booking of every spill
(metrics/world_failure_modes.json)."""

from pathlib import Path

from ehil.config import load_params, to_dict
from ehil.sim.failure_modes import failure_mode_sheet
from ehil.sim.world import PhysicsConfig
from ehil.tracking import publish

# Whether each failure mode fails is what `dvc metrics show` lists; the spill by cause, the final
# volume and the contact steps are in breakdowns/world_failure_modes.json.
HEADLINE = ("*.success",)


def main() -> None:
    cfg = load_params()
    out = Path("plots/world_failure_modes.png")
    out.parent.mkdir(exist_ok=True)
    bookings = failure_mode_sheet(out, tuple(int(v) for v in cfg.world.resolution), int(cfg.seed),
                                  PhysicsConfig(**to_dict(cfg.world.physics)))
    publish("world_failure_modes", cfg, bookings, headline=HEADLINE, artifacts=[out])
    for name, b in bookings.items():
        print(f"{name:9s} scene {b['scene']:2d}: {b['spilled_by_cause_ml']}, contact steps {b['contact_steps']}")


if __name__ == "__main__":
    main()
