"""Record teleoperated demonstrations in the world, written as a real rig writes them."""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ehil.sim.scenes import get_scene
from ehil.sim.teleop import Operator, Teleoperator
from ehil.sim.world import PhysicsConfig, PouringWorld, ResetOptions
from ehil.vocabulary import CAMERA_RESOLUTION
from ehil.vocabulary import episode_format as fmt


@dataclass(frozen=True)
class DemoSpec:
    episode_id: str
    scene: int
    seed: int
    operator: str
    operator_seed: int
    options: ResetOptions = field(default_factory=ResetOptions)
    pour_time_scale: float = 1.0  # < 1: quicker pours (the smoke profile's short episodes)


def plan_demonstrations(seed: int, seen_scenes, trials_seen: int, unseen_scenes, trials_unseen: int,
                        operators: int, pour_time_scale: float = 1.0) -> list[DemoSpec]:
    """The demonstration set: ``trials_seen`` per seen scene plus held-out demos of unseen scenes."""
    specs = []
    for scenes, trials in ((seen_scenes, trials_seen), (unseen_scenes, trials_unseen)):
        for scene in scenes:
            for trial in range(trials):
                child = np.random.SeedSequence([seed, scene, trial])
                op = (scene + trial) % operators
                specs.append(DemoSpec(
                    episode_id=f"scene{scene:02d}_trial{trial:02d}",
                    scene=int(scene),
                    seed=int(child.generate_state(1)[0]),
                    operator=f"operator{op}",
                    operator_seed=int(np.random.SeedSequence([seed, 1000 + op]).generate_state(1)[0]),
                    pour_time_scale=pour_time_scale,
                ))
    return specs


def run_teleop(world: PouringWorld, spec: DemoSpec):
    """Yield (frame, kinematics, truth, operator mode) at every 25 Hz step of one demonstration.

    The kinematics row of a frame holds the velocity commanded after seeing it,
    which is what a policy imitating the operator must output for that frame.
    """
    result = world.reset(spec.scene, spec.seed, spec.options)
    rng = np.random.default_rng(spec.seed + 1)
    op = Operator.sample(spec.operator, np.random.default_rng(spec.operator_seed))
    if spec.pour_time_scale != 1.0:
        op = Operator(**{**asdict(op), "pour_time_s": op.pour_time_s * spec.pour_time_scale})
    teleop = Teleoperator(op, world, rng, goal_ml=spec.options.goal_ml)
    while True:
        omega = teleop.act()
        kin = world.kinematics()
        kin[5] = -omega  # the command being executed from this frame on
        yield result.frame, kin, result.truth, teleop.mode
        if teleop.finished or result.done:
            return
        result = world.step(omega)


def record_demonstration(spec: DemoSpec, out_root: Path, resolution=CAMERA_RESOLUTION,
                         physics: PhysicsConfig | None = None, codec: str = "mp4v") -> dict:
    """Write one episode folder; returns a summary row (episode, scene, frames, outcome)."""
    out = Path(out_root) / spec.episode_id
    tmp = out.with_name(out.name + ".partial")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    world = PouringWorld(physics, resolution)
    fps = world.physics.fps
    writer = cv2.VideoWriter(str(tmp / fmt.VIDEO), cv2.VideoWriter_fourcc(*codec), fps, tuple(resolution))
    if not writer.isOpened():
        raise RuntimeError(f"OpenCV cannot write {codec!r} video to {tmp / fmt.VIDEO}")
    rng = np.random.default_rng(spec.seed + 2)
    clock0 = float(rng.uniform(100.0, 1000.0))  # the rig's clock does not start at zero
    kin_rows, truth_rows = [], []
    contact_steps = 0
    try:
        for i, (frame, kin, truth, mode) in enumerate(run_teleop(world, spec)):
            writer.write(frame)
            stamp = clock0 + i / fps + rng.normal(0.0, 0.002)  # logging jitter
            kin_rows.append([stamp, *kin])
            truth_rows.append({"frame": i, **truth.as_row(), "operator_mode": mode})
            contact_steps += truth.contact
    finally:
        writer.release()
    kin = np.array(kin_rows)
    kin[:, 1:4] += rng.normal(0.0, 1e-4, (len(kin), 3))  # the arm is still, but its encoders are not
    fmt.write_kinematics(tmp, kin)
    scene = get_scene(spec.scene)
    outcome = world.outcome()
    fmt.write_meta(tmp, {
        "format_version": fmt.FORMAT_VERSION,
        "episode_id": spec.episode_id,
        "scene": spec.scene,
        "source": "sim",
        "fps": fps,
        "resolution": list(resolution),
        "video_start_time": clock0,
        "tilt_axis": "-wz",
        "target_container": {"shape": scene.shape, "size": scene.size, "color": scene.color,
                             "capacity_ml": round(scene.capacity_ml, 2), "dims_cm": scene.dims_cm},
        "source_container": {"shape": "cylinder", "radius_cm": world.cup.radius * 100, "height_cm": world.cup.height * 100},
        "drink": {"type": scene.drink, "color": scene.drink_color},
        "operator": spec.operator,
        "notes": "recorded in the ehil pouring world",
    })
    pd.DataFrame(truth_rows).to_csv(tmp / fmt.GROUND_TRUTH, index=False, float_format="%.5f")
    (tmp / fmt.GROUND_TRUTH_META).write_text(json.dumps({
        "outcome": outcome,
        "seed": spec.seed,
        "options": {
            "initial_fill_ml": spec.options.initial_fill_ml,
            "goal_ml": spec.options.goal_ml,
            "additions": [asdict(a) for a in spec.options.additions],
            "perturbations": spec.options.perturbations.names(),
        },
    }, indent=2) + "\n")
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)  # a crash never leaves a half-written episode under its real name
    return {"episode_id": spec.episode_id, "scene": spec.scene, "frames": len(kin_rows),
            "success": outcome["success"], "fill_fraction": outcome["fill_fraction"],
            "spilled_ml": outcome["spilled_ml"], "failure_causes": ",".join(outcome["failure_causes"]),
            "contact_steps": contact_steps}


def _record_one(args):
    spec, out_root, resolution, physics, codec = args
    return record_demonstration(spec, out_root, resolution, physics, codec)


def record_demonstration_set(cfg, out_dir: Path | None = None, progress: bool = True, job=_record_one) -> pd.DataFrame:
    """Record the whole demonstration set of ``cfg`` (world + data.episodes) in parallel. An episode
    that cannot be recorded (it raises, or its worker process dies twice) fails the run naming it
    (``ehil.parallel.run_parallel``). ``job``: what a worker runs for an episode (tests pass one that dies)."""
    from tqdm import tqdm

    from ehil.parallel import run_parallel

    ep = cfg.data.episodes
    out_root = Path(out_dir or ep.out_dir)
    out_root.mkdir(parents=True, exist_ok=True)
    specs = plan_demonstrations(int(cfg.seed), list(ep.seen_scenes), int(ep.trials_per_seen_scene),
                                list(ep.unseen_scenes), int(ep.trials_per_unseen_scene), int(ep.operators),
                                float(ep.pour_time_scale))
    physics = PhysicsConfig(**dict(cfg.world.physics))
    resolution = tuple(int(v) for v in cfg.world.resolution)
    jobs = [(s, out_root, resolution, physics, str(cfg.world.video_codec)) for s in specs]
    bar = tqdm(total=len(jobs), desc="recording episodes", unit="episode", disable=not progress)
    rows = []
    for _, row in run_parallel(job, jobs, max(1, int(ep.workers)), lambda j: f"episode {j[0].episode_id}",
                               ordered=True, say=bar.write):
        rows.append(row)
        bar.update()
    bar.close()
    return pd.DataFrame(rows)


def summarise_recordings(summary: pd.DataFrame, seen_scenes) -> dict:
    """The demonstration set in figures: episodes, frames, the operator's success rate, its failures."""
    seen = summary[summary.scene.isin(list(seen_scenes))]
    return {
        "episodes": int(len(summary)),
        "frames": int(summary.frames.sum()),
        "teleop_success_rate_seen": float(seen.success.mean()) if len(seen) else float("nan"),
        "teleop_success_rate_all": float(summary.success.mean()),
        "teleop_failures": {str(k): int(v) for k, v in summary.failure_causes[~summary.success].value_counts().items()},
        "teleop_contact_episodes": int((summary.contact_steps > 0).sum()),
    }
