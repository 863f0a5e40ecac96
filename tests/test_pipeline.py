"""`dvc repro` of the smoke profile, from a fresh copy of the project, tracked in MLflow."""

import json
import os
import shutil
import subprocess
import sys

import pytest
import yaml
from conftest import ROOT
from omegaconf import OmegaConf

from ehil.config import compose
from ehil.tracking import read_metrics

# The product's stages as MLflow names them (DVC names a round aggregate_fill@2, train_fill_dagger@2).
STAGES = ("episodes", "ingest", "ingest_target_view", "label", "train_phase", "train_state",
          "train_state_target", "train_fill", "train_action", "train_bc", "evaluate_offline", "tune_lambda", "aggregate_fill",
          "train_fill_dagger", "aggregate_fill2", "train_fill_dagger2", "aggregate_fill3", "train_fill_dagger3",
          "aggregate_fill4", "train_fill_dagger4", "aggregate_fill5", "train_fill_dagger5", "evaluate_online", "export",
          "explain")
RESEARCH = ("world_failure_modes", "ablation", "rule_ablation", "diagnose", "hierarchy_dagger", "train_act",
            "train_bc_long_horizon", "baselines", "bc_oracle_fill", "drawn_fill_round", "design_screen")  # the laboratory's, research/dvc.yaml
METHOD_DOCUMENTS = ("success", "adaptability", "manipulability", "robustness")  # evaluate_online's figures per method


def dvc_name(stage: str) -> str:
    """A stage's name in DVC: the rounds of aggregation are foreach groups (aggregate_fill@2)."""
    import re

    m = re.fullmatch(r"(aggregate_fill|train_fill_dagger)(\d?)", stage)
    return f"{m.group(1)}@{m.group(2) or 1}" if m else stage


@pytest.fixture(scope="module")
def repro(tmp_path_factory):
    proj = tmp_path_factory.mktemp("project")
    for item in ("dvc.yaml", ".dvcignore", "pipelines", "conf", "src", "research"):
        src = ROOT / item
        (shutil.copytree if src.is_dir() else shutil.copy)(src, proj / item)
    cfg = OmegaConf.to_container(compose(["profile=smoke"], config_dir=ROOT / "conf"), resolve=True)
    (proj / "params.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    env = {**os.environ, "PATH": f"{os.path.dirname(sys.executable)}{os.pathsep}{os.environ['PATH']}",
           "MLFLOW_TRACKING_URI": f"sqlite:///{proj / 'mlflow.db'}", "DVC_NO_ANALYTICS": "1"}
    dvc = [sys.executable, "-m", "dvc"]
    run = lambda *cmd: subprocess.run(cmd, cwd=proj, env=env, capture_output=True, text=True)
    for cmd in (["git", "init", "-q"], [*dvc, "init", "-q"]):
        res = run(*cmd)
        assert res.returncode == 0, f"{cmd}: {res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    # the project's plots page and Vega-Lite templates (.dvc/config's plots section), as a clone has them
    shutil.copy(ROOT / ".dvc/plots.html", proj / ".dvc/plots.html")
    shutil.copytree(ROOT / ".dvc/plots", proj / ".dvc/plots")
    with open(proj / ".dvc/config", "a") as f:
        f.write("[plots]" + (ROOT / ".dvc/config").read_text().split("[plots]")[1])
    res = run(*dvc, "repro")
    assert res.returncode == 0, f"dvc repro: {res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return proj, env, run, dvc


def test_repro_produces_the_labelled_dataset(repro):
    proj, _, run, dvc = repro
    assert (proj / "data/labelled/labels.parquet").is_file()
    assert (proj / "data/dataset/frames.npy").is_file()
    assert (proj / "plots/label_timelines.png").is_file()
    metrics = read_metrics("label", proj)
    # Smoke pours take half the time: about half of the 12 seen-scene pours overflow (late stops) and
    # the label stage keeps them out; at least min_good_episodes (4) remain for training.
    assert metrics["episodes"] == 14 and metrics["episodes_by_split"]["train"] >= 4
    status = run(*dvc, "status", "dvc.yaml")  # the product's (the laboratory's, research/dvc.yaml, is run apart)
    assert "up to date" in status.stdout, status.stdout
    dag = run(*dvc, "dag").stdout
    assert all(dvc_name(stage) in dag for stage in STAGES)
    offline = read_metrics("offline", proj)
    assert {"hierarchy1_accuracy", "hierarchy2_accuracy", "hierarchy3_mse", "bc_mse",
            "hierarchy2_target_view_accuracy"} <= set(offline["table3"]["test"])
    # test accuracy over every test frame, train accuracy over the frames trained on (smoke: every 4th)
    import pandas as pd

    labels = pd.read_parquet(proj / "data/labelled/labels.parquet")
    train = labels[labels.split == "train"]
    assert offline["frames"] == {"train": int((train.frame % 4 == 0).sum()), "test": int((labels.split == "test").sum())}
    # BC's target (the tilt some frames ahead) comes from every frame of the pour, not from the subsample
    from ehil.data.label import add_tilt_ahead
    from ehil.models import io

    horizon = io.load(proj / "models/bc/model.pt")[1]["horizon_frames"]
    ahead = add_tilt_ahead(labels, horizon)
    ahead = ahead[(ahead.split == "train") & (ahead.frame % 4 == 0)].tilt_ahead
    assert offline["table3"]["train"]["theta_variance"] == pytest.approx(float(ahead.var(ddof=0)), rel=1e-6)
    assert (proj / "plots/confusion_state.png").is_file() and (proj / "models/action/model.pt").is_file()


def test_repro_tunes_lambda_evaluates_closed_loop_and_exports_a_bundle(repro):
    import pandas as pd

    from ehil.deploy.bundle import load_bundle

    proj, _, _, _ = repro
    tuning = yaml.safe_load((proj / "breakdowns/tune_lambda.json").read_text())
    assert tuning["lambda"] in (0.0, 0.2, 0.4) and set(tuning["grid"]) == {"0", "0.2", "0.4"}
    # the choice is a stage output beside the networks, what evaluation and export read
    assert yaml.safe_load((proj / "models/lambda.json").read_text())["lambda"] == tuning["lambda"]
    online = yaml.safe_load((proj / "breakdowns/online.json").read_text())
    trials = pd.read_csv(proj / "data/online/trials.csv")
    methods = yaml.safe_load((proj / "params.yaml").read_text())["deploy"]["methods"]
    assert methods == ["ehil", "bc", "ehil_fill_tilt_on"]  # the paper's two and the variant that pours best
    # smoke: 1 trial per scene, seen 18 + unseen 21, every method of the bundle on the same seeds
    assert len(trials[trials.suite == "success"]) == 2 * len(methods)
    assert set(trials[trials.method == "ehil"].seed) >= set(trials[trials.method == "bc"].seed)
    for variant in set(methods) - {"ehil", "bc"}:
        assert set(trials[trials.method == "ehil"].seed) == set(trials[trials.method == variant].seed), variant
    for method in methods:
        r = online["success"][method]["overall"]
        assert r["trials"] == 2 and 0.0 <= r["ci95"][0] <= r["rate"] <= r["ci95"][1] <= 1.0
        assert set(online["success"][method]["failures"]) == {"miss", "overflow", "dribble", "surge", "underfill"}
    assert set(online["adaptability"]) == set(methods) - {"bc"}  # with a graph
    assert set(online["adaptability"]["ehil"]) == {"C2", "C5"} and "lambda_ablation" not in online  # the laboratory's
    assert online["manipulability"]["ehil"]["28-90ml"]["goal_ml"] == 90
    # robustness: the smoke profile's scene 21 undisturbed, with the camera moved and with a late frame,
    # every method on the same world seed
    robust = trials[trials.suite == "robustness"]
    assert sorted(robust.method) == sorted(methods * 3) and robust.seed.nunique() == 1
    assert set(robust.case) == {"none", "camera_shift", "frame_delay"} and set(robust.scene) == {21}
    assert set(robust[robust.case == "none"].perturbations.fillna("")) == {""}
    assert not set(robust.seed) & set(trials[trials.suite != "robustness"].seed)
    for method in methods:
        for case in ("none", "camera_shift", "frame_delay"):
            assert online["robustness"][method][case]["per_scene"]["21"]["trials"] == 1
    # scenes nobody designed for: the report draw's first scene (smoke: 1 pour), every method on its seed
    drawn = trials[trials.suite == "drawn"]
    assert sorted(drawn.method) == sorted(methods) and set(drawn.scene) == {2000} and drawn.seed.nunique() == 1
    assert set(drawn.case) == {"report"} and not set(drawn.seed) & set(trials[trials.suite != "drawn"].seed)
    for method in methods:
        assert online["drawn"][method]["report"]["trials"] == 1 and online["drawn"][method]["per_shape"]
    traces = pd.read_parquet(proj / "data/online/traces.parquet")
    assert set(traces.trial_id) == set(trials.trial_id)
    assert list((proj / "data/online/videos").glob("*.mp4"))
    bundle = load_bundle(proj / "bundle")
    assert bundle.manifest["lambda"] == tuning["lambda"]
    assert bundle.manifest["metrics"]["online"]["success"]["ehil"]["overall"]["trials"] == 2
    # the bundle ships what its methods run: ehil_fill_tilt_on reads round 5's fill network on the target's view
    assert set(bundle.manifest["files"]) == {f"{n}.onnx" for n in ("phase", "state", "action", "bc", "fill_dagger5")}
    assert bundle.manifest["views"]["target"]["resize"] == [72, 50]
    # where the demonstrators slowed down (the label stage's) and the shipped preset's rules, in the manifest
    assert 0.8 < bundle.manifest["demonstrators"]["retreat_fill"] < 1.0
    demonstrators = json.loads((proj / "data/labelled/demonstrators.json").read_text())
    assert bundle.manifest["demonstrators"]["retreat_fill"] == demonstrators["retreat_fill"]
    shipped_rules = bundle.manifest["method_configs"]["ehil_fill_tilt_on"]["rules"]
    assert list(shipped_rules) == list(yaml.safe_load((ROOT / "conf/method/ehil_fill_tilt_on.yaml").read_text())["rules"])
    # Table III of every trained network in breakdowns/offline.json, of the bundle's own in its manifest
    offline = yaml.safe_load((proj / "breakdowns/offline.json").read_text())
    assert {"fill_mae", "hierarchy2_target_view_accuracy", "fill_dagger3_mae", "fill_dagger4_mae", "fill_dagger5_mae"} <= set(
        offline["table3"]["test"])
    shipped = bundle.manifest["metrics"]["offline"]["test"]
    assert {"hierarchy1_accuracy", "hierarchy2_accuracy", "hierarchy3_mse", "bc_mse", "fill_dagger5_mae"} <= set(shipped)
    assert not {"fill_mae", "fill_dagger_mae", "fill_dagger3_mae", "fill_dagger4_mae",
                "hierarchy2_target_view_accuracy"} & set(shipped)
    assert shipped["hierarchy2_accuracy"] == offline["table3"]["test"]["hierarchy2_accuracy"]
    # the round of aggregation: ehil_fill_stop's rollouts on the smoke profile's scene 18, and the network trained on them
    rollouts = pd.read_parquet(proj / "data/fill_rollouts/index.parquet")
    assert set(rollouts.scene) == {18} and rollouts.trial_id.nunique() == 1 and rollouts.fill.max() > 0
    agg = read_metrics("aggregate_fill", proj)
    assert agg["frames"] == len(rollouts) and agg["rollouts"]["trials"] == 1
    from ehil.models import io

    dagger = io.load(proj / "models/fill_dagger/model.pt")[1]
    assert dagger["initialised_from"] == "fill" and dagger["aggregated"]["rounds"] == 1
    assert dagger["aggregated"]["frames"] == len(rollouts) and "retreat_fill" not in dagger
    # the second round: ehil_fill_reckon's rollouts on round 1's network, and a network trained on both rounds
    round2 = pd.read_parquet(proj / "data/fill_rollouts2/index.parquet")
    assert set(round2.scene) == {18} and set(round2.trial_id.str.split("_").str[1]) == {"round2"}
    assert not set(round2.seed) & set(rollouts.seed)
    agg2 = read_metrics("aggregate_fill2", proj)
    assert agg2["frames"] == len(round2) and agg2["rollouts"]["trials"] == 1
    doc = io.load(proj / "models/fill_dagger2/model.pt")[1]
    assert doc["initialised_from"] == "fill_dagger" and doc["aggregated"]["rounds"] == 2
    assert doc["aggregated"]["frames"] == len(rollouts) + len(round2)
    # the third round: ehil_fill_lead's rollout on round 2's network, with ice added (the smoke profile's situation)
    round3 = pd.read_parquet(proj / "data/fill_rollouts3/index.parquet")
    records3 = pd.read_csv(proj / "data/fill_rollouts3/rollouts.csv")
    assert set(records3.case) == {"round3_ice"} and records3.added_ml.gt(0).all() and set(round3.scene) == {18}
    doc3 = io.load(proj / "models/fill_dagger3/model.pt")[1]
    assert doc3["initialised_from"] == "fill_dagger2" and doc3["aggregated"]["rounds"] == 3
    assert doc3["aggregated"]["frames"] == len(rollouts) + len(round2) + len(round3)
    # the fourth round: the shipped rules on round 3's network, in a drawn scene of the design draw no design trial pours
    round4 = pd.read_parquet(proj / "data/fill_rollouts4/index.parquet")
    records4 = pd.read_csv(proj / "data/fill_rollouts4/rollouts.csv")
    assert set(round4.scene) == {1001} and set(records4.method) == {"ehil_fill_ends_pour_dagger3"}
    design = pd.read_csv(proj / "data/online/trials.csv")
    assert not set(records4.seed) & set(design.seed)  # no suite's trial, the report draw's included
    doc4 = io.load(proj / "models/fill_dagger4/model.pt")[1]
    assert doc4["initialised_from"] == "fill_dagger3" and doc4["aggregated"]["rounds"] == 4
    assert doc4["aggregated"]["frames"] == len(rollouts) + len(round2) + len(round3) + len(round4)
    # the fifth round: the shipped rules on round 4's network, in a drawn scene of the design draw (bowls, by default)
    round5 = pd.read_parquet(proj / "data/fill_rollouts5/index.parquet")
    records5 = pd.read_csv(proj / "data/fill_rollouts5/rollouts.csv")
    assert set(round5.scene) == {1003} and set(records5.method) == {"ehil_fill_tilt_on_dagger4"}
    assert not set(records5.seed) & set(design.seed) and not set(records5.seed) & set(records4.seed)
    doc5 = io.load(proj / "models/fill_dagger5/model.pt")[1]
    assert doc5["initialised_from"] == "fill_dagger4" and doc5["aggregated"]["rounds"] == 5
    assert doc5["aggregated"]["frames"] == len(rollouts) + len(round2) + len(round3) + len(round4) + len(round5)
    assert read_metrics("export", proj)["matches_evaluated_bundle"] is True


def test_the_laboratory_diagnoses_the_closed_loop_with_a_ladder_on_the_same_trials(repro):
    import re

    import pandas as pd

    from ehil.models import io

    proj, _, run, dvc = repro
    assert not (proj / "breakdowns/diagnose.json").exists()  # not the product's: `dvc repro` does not run it
    res = run(*dvc, "repro", "research/dvc.yaml")
    assert res.returncode == 0, f"dvc repro research/dvc.yaml: {res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    assert "up to date" in run(*dvc, "status", "research/dvc.yaml").stdout
    ran = set(re.findall(r"Running stage '([^']+)'", res.stdout))
    assert ran == {f"research/dvc.yaml:{s}" for s in RESEARCH}, ran  # the product's stages were up to date
    assert (proj / "plots/world_failure_modes.png").is_file()
    # the ablation: every method on the product's success trials, and the paper's EHIL against lambda
    ablation = json.loads((proj / "breakdowns/ablation.json").read_text())
    online_doc = json.loads((proj / "breakdowns/online.json").read_text())
    from ehil.policy.methods import known_methods

    assert set(ablation["success"]) == set(known_methods(ROOT / "conf", laboratory=True))
    assert ablation["lambda_ablation"]["0.3"]["trials"] == 1
    for m in online_doc["success"]:  # the product's methods: the same trials, the same outcomes
        assert ablation["success"][m]["overall"] == online_doc["success"][m]["overall"], m
    # the baselines: the paper's EHIL and BC, BC at its honest best, the ACT-style policy, on the product's trials
    base = json.loads((proj / "breakdowns/baselines.json").read_text())
    assert set(base["success"]) == {"ehil", "bc", "bc_long_horizon", "act"} == set(base["pour_ends"])
    for m in ("ehil", "bc"):  # the paper's: the same trials, the same outcomes as evaluate_online's
        assert base["success"][m]["overall"] == online_doc["success"][m]["overall"], m
    assert {r["method"] for r in base["against_ehil"]} == set(base["success"])
    for suite in ("adaptability", "manipulability", "robustness", "drawn"):  # each suite with its methods
        assert set(base[suite]) == set(base["runs"][suite]), suite
    assert "bc" in base["adaptability"] and "bc" not in online_doc["adaptability"]  # Table IV for BC: the lab's
    lab_trials, product_trials = (pd.read_csv(proj / d / "trials.csv") for d in ("data/baselines", "data/online"))
    key = ["suite", "case", "scene", "seed"]  # the same pours as evaluate_online's, suite by suite
    assert set(map(tuple, lab_trials[lab_trials.suite != "adaptability"][key].to_numpy())) <= \
        set(map(tuple, product_trials[key].to_numpy()))
    assert (proj / "models/act/model.pt").is_file() and (proj / "models/bc_long_horizon/model.pt").is_file()
    # BC's oracle rung: BC fed the true fill, on the paper's BC's success trials, labelled a diagnosis
    oracle = json.loads((proj / "breakdowns/bc_oracle_fill.json").read_text())
    assert set(oracle["success"]) == {"bc_oracle_fill", "bc", "bc_long_horizon"} and oracle["diagnostic"] == ["bc_oracle_fill"]
    assert oracle["success"]["bc_oracle_fill"]["overall"]["trials"] == base["success"]["bc"]["overall"]["trials"]
    assert (proj / "data/bc_oracle_fill/models/bc/model.pt").is_file() and not (proj / "data/.bc_oracle_fill_frames").exists()
    # the rule ablation: the shipped method, each rule left out, the paper's EHIL, on the design draw alone
    rules = json.loads((proj / "breakdowns/rule_ablation.json").read_text())
    assert rules["draw"] == "design" and set(rules["methods"]) == {"ehil_fill_tilt_on", "ehil"}
    shipped = yaml.safe_load((proj / "conf/method/ehil_fill_tilt_on.yaml").read_text())["rules"]
    assert list(rules["rules"]) == list(shipped) and all(r["trials"] == 1 for r in rules["rules"].values())
    ablated = pd.read_csv(proj / "data/rule_ablation/trials.csv")
    drawn = ablated[ablated.suite == "drawn"]  # pours from empty, and the same scene started part-full
    assert set(drawn.scene) == {1000} and drawn.seed.nunique() == 1 and len(drawn) == len(shipped) + 2
    part = ablated[ablated.suite == "part_full"]
    assert set(part.scene) == {1000} and set(part.case) == {"A2", "A3", "B23"} and len(part) == 3 * len(drawn)
    assert part.seed.nunique() == 3 and not set(part.seed) & set(drawn.seed)
    assert all(r["trials"] == 3 for r in rules["part_full"]["rules"].values()) and set(rules["keep"]) == set(shipped)
    steep = ablated[ablated.suite == "steep_source"]  # design scenes whose source pours only above 1.19 rad
    assert set(steep.scene) == set(rules["steep_source"]["scenes"]) == {1285} and len(steep) == len(drawn)
    assert all(r["trials"] == 1 for r in rules["steep_source"]["rules"].values())
    assert not set(ablated.seed) & set(pd.read_csv(proj / "data/online/trials.csv").seed)
    # the design screen: the shipped method, the candidates and the paper's EHIL on both design draws
    screen = json.loads((proj / "breakdowns/design_screen.json").read_text())
    assert list(screen["draws"]) == ["design", "design_tables"]
    assert all(set(d) == {"ehil_fill_tilt_on", "ehil_fill_fast_stream", "ehil"} for d in screen["draws"].values())
    gains = screen["candidates"]["ehil_fill_fast_stream"]["paired"]
    assert set(gains) == {"design", "design_tables"} and all(g["trials"] == 1 for g in gains.values())
    screened = pd.read_csv(proj / "data/design_screen/trials.csv")
    assert set(screened.scene) == {1000, 3000} and len(screened) == 2 * 3
    assert not set(screened.seed) & set(pd.read_csv(proj / "data/online/trials.csv").seed)
    # DAgger of the robot's frames for F1/F2: the paper's EHIL on its new networks, on the trials the
    # paper's EHIL and the shipped method ran on the old ones (the design draw's, the report draw's, success)
    dagger = json.loads((proj / "breakdowns/hierarchy_dagger.json").read_text())
    assert set(dagger["suites"]) == {"design draw", "report draw", "success"}
    for g, s in dagger["suites"].items():
        assert set(s) == {"ehil_hierarchy_dagger", "ehil", "ehil_fill_tilt_on"}, g
        assert s["ehil"]["trials"] == s["ehil_hierarchy_dagger"]["trials"] == s["ehil"]["gain"]["trials"] > 0
    online_ehil = online_doc["success"]["ehil"]["overall"]
    assert dagger["suites"]["success"]["ehil"]["successes"] == online_ehil["successes"]
    assert dagger["rollouts"]["rollouts"]["trials"] == 1 and dagger["rollouts"]["frames"] > 0
    index = pd.read_parquet(proj / "data/hierarchy_dagger/rollouts/index.parquet")
    assert index.phase.is_monotonic_increasing or index.trial_id.nunique() > 1
    assert set(dagger["offline"]) == {"ehil", "ehil_hierarchy_dagger"}
    for kind in ("phase", "state", "action"):
        assert (proj / "data/hierarchy_dagger/models" / kind / "model.pt").is_file()
    # one more round of the fill network on drawn design scenes: the shipped method, its network before and after
    drawn = json.loads((proj / "breakdowns/drawn_fill_round.json").read_text())
    assert set(drawn["suites"]) == {"design draw"} and drawn["rollouts"]["round"] == 6
    s = drawn["suites"]["design draw"]
    assert s["ehil_fill_tilt_on"]["trials"] == s["after the drawn round"]["trials"] == s["gain"]["trials"] > 0
    rolled = pd.read_csv(proj / "data/drawn_fill_round/rollouts.csv")
    assert set(rolled.scene) == {1002} and not set(rolled.seed) & set(ablated.seed)
    doc6 = io.load(proj / "data/drawn_fill_round/models/fill_dagger5/model.pt")[1]
    assert doc6["initialised_from"] == "fill_dagger5" and doc6["aggregated"]["rounds"] == 6
    assert io.load(proj / "models/fill_dagger5/model.pt")[1]["aggregated"]["rounds"] == 5  # the product's is kept
    ladder = yaml.safe_load((proj / "breakdowns/diagnose.json").read_text())
    rungs = ladder["rungs"]
    methods = yaml.safe_load((proj / "params.yaml").read_text())["deploy"]["methods"]
    assert list(rungs) == ["operator", "oracle_both", "oracle_state", "oracle_phase", "ehil", "bc",
                           *sorted(set(methods) - {"ehil", "bc"})]
    for name, r in rungs.items():
        assert r["overall"]["trials"] == 2 and 0.0 <= r["overall"]["ci95"][0] <= r["overall"]["ci95"][1] <= 1.0
        assert r["diagnostic"] == name.startswith("oracle")
    trials = pd.read_csv(proj / "data/diagnose/ladder_trials.csv")
    online = pd.read_csv(proj / "data/online/trials.csv")
    online = online[online.suite == "success"]
    for rung, g in trials.groupby("rung"):  # every rung on the success suite's scenes and seeds
        assert sorted(zip(g.scene, g.seed)) == sorted(zip(online[online.method == "ehil"].scene,
                                                          online[online.method == "ehil"].seed)), rung
    assert trials[trials.rung.str.startswith("oracle")].diagnostic.all()
    assert 0.5 < ladder["slow_fill"] < 1.0
    assert (proj / "plots/diagnose_ladder.png").is_file()
    # the fill networks' closed-loop readings (a diagnostic: the truth after the pour), per method that reads one
    assert set(ladder["fill_reading"]) <= {m for m in methods if m.startswith("ehil_fill_")}
    assert all(f["diagnostic"] for f in ladder["fill_reading"].values())


def test_repro_explains_predictions_perturbations_and_failures(repro):
    import pandas as pd

    proj, _, _, _ = repro
    explain = yaml.safe_load((proj / "breakdowns/explain.json").read_text())
    pred = explain["prediction"]
    assert set(pred["methods"]) == {"ehil", "ehil_fill_tilt_on"}  # the paper's EHIL and the shipped variant
    for r in pred["methods"].values():  # smoke: scenes 18 and 21 (camera shifted), and the report draw's first
        assert r["predictions"] == r["paper_criteria"]["predictions"] == 3 and 0 <= r["correct"] <= 3
        assert set(r["by_criterion"]) == {"0", "1", "2", "3", "4", "5"}
        assert all({"precision", "recall", "precision_ci95", "recall_ci95"} <= set(c) for c in r["by_criterion"].values())
    assert set(pred["by_source"]) == {"listed", "drawn"}
    assert all(pred["by_source"]["drawn"][m]["predictions"] == 1 for m in pred["methods"])
    assert (proj / "data/explain/prediction/criteria_drawn.png").is_file()
    # criterion 4 reads what each method stops on: F2's N for the paper's EHIL, its fill network for the variant
    assert pred["criterion_4"]["ehil"]["reading"] == "F2 reaches N"
    assert pred["criterion_4"]["ehil_fill_tilt_on"]["reading"].startswith("fill_dagger5 reads")
    assert all(c["held_out_demonstrations"] > 0 and c["tolerance_frames"] >= 0 for c in pred["criterion_4"].values())
    table = pd.read_csv(proj / "data/explain/prediction.csv", dtype={"criteria": str})
    assert set(table.columns) >= {"method", "predicted_success", "predicted_success_paper", "actual_success", "correct",
                                  "criteria", "goal_offset_frames", "rehearsal_successes"}
    assert (table.correct == (table.predicted_success == table.actual_success)).all()
    # More criteria only add predicted failures; criterion 5 fired exactly where most rehearsal pours failed.
    assert (table.predicted_success <= table.predicted_success_demonstration).all()
    assert (table.predicted_success_demonstration <= table.predicted_success_paper).all()
    fired = table.criteria.fillna("").str.split()
    assert (fired.apply(lambda c: "5" in c) == (2 * table.rehearsal_successes <= table.rehearsals)).all()
    assert len(explain["prediction_tasks"]) == len(table) == 6
    assert set(table[table.source == "drawn"].scene) == {2000}
    assert set(explain["perturbations"]) == {"hand", "occluder", "baseline"}
    assert 0.0 <= explain["perturbations"]["occluder"]["state_changed_frac"] <= 1.0
    assert (proj / "data/explain/perturbations/gradcam_occluder.png").is_file()
    failed = pd.read_csv(proj / "data/online/trials.csv").query("method == 'ehil' and not success")
    assert explain["failure_traces"]["failed_trials"] == len(failed)
    for trial_id in failed.trial_id:
        doc = yaml.safe_load((proj / "data/explain/traces" / f"{trial_id}.json").read_text())
        assert doc["explanation"] and doc["graph"]["desired"][0] == 0


def test_explain_notebook_walks_through_one_trial(repro, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    proj, env, _, _ = repro
    nb = nbformat.read(ROOT / "notebooks/explain_trial.ipynb", as_version=4)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", env["MLFLOW_TRACKING_URI"])
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(proj)}}).execute()
    images = [o for cell in nb.cells for o in cell.get("outputs", []) if "image/png" in o.get("data", {})]
    assert len(images) >= 2  # the logical graph and the Grad-CAM sheet
    text = "".join(o.get("text", "") for cell in nb.cells for o in cell.get("outputs", []))
    assert "EHIL trials of the success suite" in text and "desired" in text


def test_each_stage_is_an_mlflow_run_with_params_metrics_artifacts_and_tags(repro):
    from mlflow.tracking import MlflowClient

    proj, env, _, _ = repro
    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    exp = client.get_experiment_by_name("ehil")
    all_runs = client.search_runs([exp.experiment_id])
    runs = {r.data.tags["dvc.stage"]: r for r in all_runs if r.data.tags.get("dvc.stage") in STAGES}
    assert set(runs) == set(STAGES)
    # One `dvc repro`, one parent run holding every stage's run.
    parents = {r.data.tags.get("mlflow.parentRunId") for r in runs.values()}
    assert len(parents) == 1
    parent = client.get_run(parents.pop())
    assert parent.data.tags["ehil.kind"] == "dvc-repro" and parent.data.params["profile"] == "smoke"
    assert parent.data.tags["git.commit"] and parent.info.status == "FINISHED"
    # The pipeline's run lasts from dvc's start to its last stage's end, and shows the headline figures.
    assert parent.info.start_time <= min(r.info.start_time for r in runs.values())
    assert parent.info.end_time >= max(r.info.end_time for r in runs.values())
    assert {"online.success.ehil.overall.rate", "offline.table3.test.hierarchy2_accuracy", "explain.prediction.methods.ehil.correct",
            "train_state.val_acc"} <= set(parent.data.metrics)
    assert not [k for k in parent.data.metrics if ".per_scene." in k]  # breakdowns stay on the stage's run
    # One figure, one name: each headline figure of metrics/ is on the pipeline's run by that name and value.
    import math

    lab = set(RESEARCH)  # the laboratory's runs are not under the product's `dvc repro` run
    in_dvc = {k: float(v) for f in sorted((proj / "metrics").glob("*.json")) if f.stem not in lab
              for k, v in _leaves(json.loads(f.read_text())) if isinstance(v, (int, float)) and not isinstance(v, bool)}
    assert len(in_dvc) > 50 and "online.success.ehil.overall.rate" in in_dvc
    differ = {k: (v, parent.data.metrics.get(k)) for k, v in in_dvc.items()
              if k not in parent.data.metrics or not (math.isclose(v, parent.data.metrics[k], rel_tol=1e-12)
                                                      or math.isnan(v) and math.isnan(parent.data.metrics[k]))}
    assert not differ, list(differ.items())[:5]
    # A stage's run lasts as long as its process: evaluate_online's closed loop is not 0.2 s.
    online_run = runs["evaluate_online"].info
    assert online_run.end_time - online_run.start_time > 5000
    # The experiment opens in the UI's model-training view, not the GenAI one.
    assert exp.tags["mlflow.experimentKind"] == "custom_model_development"
    train = runs["train_state"]
    assert {"train_loss", "val_loss", "train_acc", "val_acc"} <= set(train.data.metrics)  # the epochs' curves
    assert train.data.metrics["train_state.val_acc"] == read_metrics("train_state", proj)["val_acc"]  # the stage's figure
    assert len(client.get_metric_history(train.info.run_id, "val_loss")) == 1  # one per epoch (smoke: 1 epoch)
    assert {"model", "checkpoint", "training_curves.png", "config.yaml"} <= {a.path for a in client.list_artifacts(train.info.run_id)}
    label = runs["label"]
    assert label.data.params["data.label.n_states"] == "8" and label.data.params["profile"] == "smoke"
    assert label.data.metrics["label.episodes"] == 14 and "label.phase_counts.2" in label.data.metrics
    assert len(label.data.tags["data.hash"]) == 32 and "git.commit" in label.data.tags
    artifacts = {a.path for a in client.list_artifacts(label.info.run_id)}
    assert {"config.yaml", "episodes.csv", "deploy_stats.json", "demonstrators.json", "label_timelines.png",
            "report.md"} <= artifacts
    online = runs["evaluate_online"]
    assert "online.success.ehil.overall.rate" in online.data.metrics and "online.success.bc.unseen.trials" in online.data.metrics
    # one child run per method, its figures named as DVC, the stage's run and a sweep job name them
    per_method = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{online.info.run_id}'")
    methods = yaml.safe_load((proj / "params.yaml").read_text())["deploy"]["methods"]
    assert sorted(r.data.tags["method"] for r in per_method) == sorted(methods) and len(methods) == 3
    for r in per_method:
        m = r.data.tags["method"]
        mine = {k: v for k, v in online.data.metrics.items() if f".{m}." in k and k.split(".")[1] in METHOD_DOCUMENTS}
        assert mine and {k: r.data.metrics.get(k) for k in mine} == mine, m
    variant = next(r for r in per_method if r.data.tags["method"] == "ehil_fill_tilt_on")
    assert variant.data.params["method.rules.reckoned_stop.frames"] == "25"  # how the variant differs, in the compare view
    assert variant.data.params["method.rules.slowing_onset.omega"] == "-0.0515"
    assert variant.data.params["method.rules.hold_back_f1.margin"] == "0.0"  # what it changes of ehil_fill_stream_tilt
    assert {"trials.csv", "online_success.png", "videos"} <= {a.path for a in client.list_artifacts(online.info.run_id)}
    export = runs["export"]
    assert "manifest.json" in {a.path for a in client.list_artifacts(export.info.run_id, "bundle")} | {
        a.path.split("/")[-1] for a in client.list_artifacts(export.info.run_id, "bundle")}
    versions = client.search_model_versions("name = 'ehil-pouring'")
    assert [v.run_id for v in versions] == [export.info.run_id]
    # every network a logged model of the export run (the onnx flavour: no pickle), with its signature
    import mlflow

    mlflow.set_tracking_uri(env["MLFLOW_TRACKING_URI"])
    logged = {m.name: m for m in mlflow.search_logged_models(experiment_ids=[exp.experiment_id], output_format="list",
                                                             filter_string=f"source_run_id = '{export.info.run_id}'")}
    assert {"phase", "state", "action", "bc", "fill_dagger5"} <= set(logged) and "fill" not in logged  # the bundle's
    state = mlflow.pyfunc.load_model(logged["state"].model_uri)
    assert [i.name for i in state.metadata.signature.inputs] == ["x"]
    import numpy as np

    assert state.predict({"x": np.zeros((2, 3, 48, 64), np.float32)})["p_state"].shape == (2, 10)
    assert runs["episodes"].data.metrics["episodes.teleop_success_rate_seen"] >= 0.5


def test_a_multirun_of_two_jobs_gives_two_child_runs_under_one_parent(repro):
    import pandas as pd
    from mlflow.tracking import MlflowClient

    proj, env, run, _ = repro
    res = run(sys.executable, "pipelines/experiment.py", "-m", "method=ehil,bc", "profile=smoke",
              "trainer.enable_progress_bar=false")
    assert res.returncode == 0, res.stderr[-3000:]
    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    exp = client.get_experiment_by_name("ehil")
    sweeps = client.search_runs([exp.experiment_id], "tags.`ehil.kind` = 'sweep'")
    assert len(sweeps) == 1
    jobs = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{sweeps[0].info.run_id}'")
    assert sorted(r.data.tags["method"] for r in jobs) == ["bc", "ehil"]
    ehil = next(r for r in jobs if r.data.tags["method"] == "ehil")
    # named as the pipeline names them, with the pipeline's artefacts, and no per-job paths as params
    assert "offline.table3.test.hierarchy2_accuracy" in ehil.data.metrics and "online.success.ehil.overall.rate" in ehil.data.metrics
    bc = next(r for r in jobs if r.data.tags["method"] == "bc")
    assert "online.success.bc.seen.rate" in bc.data.metrics and "online.success.bc.per_scene.18.rate" in bc.data.metrics
    # Table IV's suite for the method with a logical graph alone: each case and all of them
    assert {"online.adaptability.ehil.C2.rate", "online.adaptability.ehil.C5.rate"} <= set(ehil.data.metrics)
    assert ehil.data.metrics["online.adaptability.ehil.overall.trials"] == 2
    assert not any(k.startswith("online.adaptability.") for k in bc.data.metrics)
    # one figure, one name: what `dvc metrics show` names online.success.ehil.overall.rate is that in a job
    in_dvc = dict(_leaves({"online": read_metrics("online", proj)}))
    assert "online.success.ehil.overall.rate" in in_dvc and "online.success.ehil.seen.rate" in ehil.data.metrics
    assert {k for k in ehil.data.metrics if k.startswith("online.success.ehil.")} >= {
        k for k in in_dvc if k.startswith("online.success.ehil.")}
    # each job's run lasts as long as the job: they follow one another inside the sweep's run
    sweep = sweeps[0].info
    first, second = sorted((r.info for r in jobs), key=lambda i: i.start_time)
    assert sweep.start_time <= first.start_time and first.end_time <= second.start_time
    assert second.end_time <= sweep.end_time
    for job in (ehil, bc):
        assert {"trials.csv", "metrics.json", "config.yaml"} <= {a.path for a in client.list_artifacts(job.info.run_id)}
        job_dir = proj / job.data.tags["ehil.job_dir"]  # every decision of its trials, for reading its failures
        trial_ids = set(pd.read_csv(job_dir / "trials.csv").trial_id)
        assert set(pd.read_parquet(job_dir / "traces.parquet", columns=["trial_id"]).trial_id) == trial_ids
    assert ehil.data.params["train.out_dir"] == bc.data.params["train.out_dir"] == "models"
    assert ehil.data.tags["ehil.job_dir"].startswith("multirun/") and ehil.data.tags["ehil.job_dir"] != bc.data.tags["ehil.job_dir"]
    assert ehil.data.metrics["tune_lambda.lambda"] in (0.0, 0.2, 0.4)  # the job tunes lambda for its networks, as the pipeline does
    hierarchies = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{ehil.info.run_id}'")
    assert sorted(r.info.run_name for r in hierarchies) == ["train_action", "train_phase", "train_state"]


def test_a_sweep_job_of_ehil_fill_dagger_runs_its_round_of_aggregation(repro):
    """A job's method whose networks need a step that is not a training (aggregate_fill) runs it in
    order, in the job's own folders, as a child run beside the trainings."""
    from mlflow.tracking import MlflowClient

    proj, env, run, _ = repro
    pipelines_rollouts = (proj / "data/fill_rollouts/index.parquet").stat().st_mtime_ns
    res = run(sys.executable, "pipelines/experiment.py", "method=ehil_fill_dagger", "profile=smoke",
              "trainer.enable_progress_bar=false", "hydra.run.dir=outputs/fill_dagger_job")
    assert res.returncode == 0, res.stderr[-3000:]
    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    exp = client.get_experiment_by_name("ehil")
    job = client.search_runs([exp.experiment_id], "tags.method = 'ehil_fill_dagger' and tags.`ehil.kind` = 'experiment'")
    assert len(job) == 1 and "online.success.ehil_fill_dagger.overall.rate" in job[0].data.metrics
    steps = {r.info.run_name: r for r in client.search_runs(
        [exp.experiment_id], f"tags.`mlflow.parentRunId` = '{job[0].info.run_id}'")}
    assert set(steps) == {"train_phase", "train_state", "train_action", "train_state_target", "train_fill",
                          "aggregate_fill", "train_fill_dagger"}
    assert steps["aggregate_fill"].data.metrics["aggregate_fill.frames"] > 0
    job_dir = proj / "outputs/fill_dagger_job"
    assert (job_dir / "fill_rollouts/index.parquet").is_file() and (job_dir / "models/fill_dagger/model.pt").is_file()
    assert (proj / "data/fill_rollouts/index.parquet").stat().st_mtime_ns == pipelines_rollouts  # the pipeline's, untouched


def test_compare_notebook_reads_the_sweep_runs(repro, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    proj, env, run, _ = repro
    if not any((proj / "multirun").glob("*")):
        res = run(sys.executable, "pipelines/experiment.py", "-m", "method=ehil,bc", "profile=smoke",
                  "trainer.enable_progress_bar=false")
        assert res.returncode == 0, res.stderr[-3000:]
    nb = nbformat.read(ROOT / "notebooks/compare_methods.ipynb", as_version=4)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", env["MLFLOW_TRACKING_URI"])  # the kernel inherits it
    NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(proj)}}).execute()
    text = "".join(o.get("text", "") for cell in nb.cells for o in cell.get("outputs", []))
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    jobs = client.search_runs([client.get_experiment_by_name("ehil").experiment_id], "tags.`ehil.kind` = 'experiment'")
    # every job of the experiment, whichever sweeps ran before (a single ehil_fill_dagger job may be among them)
    assert f"{len(jobs)} experiment runs: " in text and "ehil: 1" in text and "bc: 1" in text
    assert any("image/png" in o.get("data", {}) for cell in nb.cells for o in cell.get("outputs", []))


def test_git_versions_the_metrics_so_dvc_compares_revisions(repro):
    """metrics/*.json are cache: false outputs: git holds them, so `dvc metrics diff HEAD` and
    `dvc exp show` read every revision's figures, not only the workspace's."""
    proj, env, run, dvc = repro
    shutil.copy(ROOT / ".gitignore", proj / ".gitignore")
    for cmd in (["git", "add", "-A"], ["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "smoke"]):
        res = run(*cmd)
        assert res.returncode == 0, res.stderr
    tracked = run("git", "ls-files").stdout.split()
    assert "metrics/online.json" in tracked and not [f for f in tracked if f.startswith(("data/", "models/", "bundle/"))]
    diff = run(*dvc, "metrics", "diff", "HEAD", "--json")
    assert diff.returncode == 0 and "failed to load" not in diff.stderr, diff.stderr
    plots = run(*dvc, "plots", "diff", "HEAD", "--json")  # plots are DVC-cached: HEAD's load from the cache
    assert plots.returncode == 0 and "failed to load" not in plots.stderr.lower(), plots.stderr
    assert "plots/online_success.csv" in plots.stdout
    shown = run(*dvc, "exp", "show", "--json")
    assert shown.returncode == 0, shown.stderr
    commit = [r for r in json.loads(shown.stdout) if r["rev"] != "workspace"]
    assert len(commit) == 1, shown.stdout[:2000]
    online = commit[0]["data"]["metrics"]["metrics/online.json"]["data"]["online"]
    committed = json.loads(run("git", "show", "HEAD:breakdowns/online.json").stdout)
    assert online["success"]["ehil"]["overall"]["rate"] == committed["success"]["ehil"]["overall"]["rate"]
    assert "breakdowns/online.json" in tracked


def test_dvc_metrics_show_the_pipelines_headline_in_a_terminals_width(repro):
    """`dvc metrics show` and `dvc exp show` list the pipeline's one metrics file, each method's
    overall success (issue 37: 142 columns, 4,302 characters, were too many to read); every other
    stage's figures are plain outputs in metrics/ (its headline, on the `dvc repro` run) and
    breakdowns/ (the whole document), which `dvc metrics show <file>` reads. The README's
    commands print at most 160 characters a line."""
    proj, env, run, dvc = repro
    shown = run(*dvc, "metrics", "show", "--json")
    assert shown.returncode == 0, shown.stderr
    files = json.loads(shown.stdout)[""]["data"]
    assert list(files) == ["metrics/online.json"], list(files)
    methods = read_metrics("online", proj)["success"]
    every = dict(_leaves(files["metrics/online.json"]["data"]))
    assert set(every) == {f"online.success.{m}.overall.rate" for m in methods}
    full = json.loads((proj / "breakdowns/online.json").read_text())
    assert {m: every[f"online.success.{m}.overall.rate"] for m in methods} == {
        m: full["success"][m]["overall"]["rate"] for m in methods}
    assert "per_scene" in full["success"]["ehil"] and "bundle_files_sha256" in full
    assert set(full["adaptability"]["ehil"]["C2"]) >= {"rate", "successes", "trials", "ci95"}
    stage = run(*dvc, "metrics", "show", "metrics/offline.json", "--json")  # a stage's own, by its path
    assert stage.returncode == 0 and "hierarchy2_accuracy" in stage.stdout, stage.stderr
    readme = (ROOT / "README.md").read_text()
    for cmd in (["metrics", "show"], ["dag", "--md"], _readme_exp_show(readme)):
        res = subprocess.run([*dvc, *cmd], cwd=proj, env={**env, "COLUMNS": "400"}, capture_output=True, text=True)
        assert res.returncode == 0, (cmd, res.stderr)
        widest = max(map(len, res.stdout.splitlines()))
        assert widest <= 160, f"dvc {' '.join(cmd)}: {widest} characters wide"
        if cmd[0] == "exp":
            assert "Experiment" in res.stdout and "online.success.ehil.overall.rate" in res.stdout, res.stdout


def _readme_exp_show(readme: str) -> list:
    """The README's `dvc exp show` line, as arguments."""
    import shlex

    line = next(ln for ln in readme.splitlines() if ln.startswith("dvc exp show"))
    return shlex.split(line.split("#")[0])[1:]


def _leaves(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def _text(dom: str) -> str:
    import html
    import re

    dom = re.sub(r"<script.*?</script>|<style.*?</style>", " ", dom, flags=re.S)
    return html.unescape(re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", dom)))


@pytest.mark.slow
def test_the_mlflow_ui_shows_the_runs_metrics_artefacts_registry_and_a_chart_of_ehil_against_bc(repro, render_page):
    """The real UI server (`mlflow server` on the smoke pipeline's SQLite store) in headless
    Chromium: the runs table, one run's metrics and artefacts, the model registry, and a chart
    comparing EHIL's and BC's closed-loop success (evaluate_online's runs of each method)."""
    import re

    from mlflow.tracking import MlflowClient

    proj, env, run, _ = repro
    if not any((proj / "multirun").glob("*")):  # the two-job sweep, as the compare notebook reads it
        res = run(sys.executable, "pipelines/experiment.py", "-m", "method=ehil,bc", "profile=smoke",
                  "trainer.enable_progress_bar=false")
        assert res.returncode == 0, res.stderr[-3000:]
    server, base = _mlflow_server(proj, env, "--backend-store-uri", env["MLFLOW_TRACKING_URI"])
    try:
        client = MlflowClient(tracking_uri=base)
        exp = client.get_experiment_by_name("ehil").experiment_id
        online = client.search_runs([exp], "tags.`dvc.stage` = 'evaluate_online'")[0]
        table = _text(render_page(f"{base}/#/experiments/{exp}/runs", wait_ms=20000))
        # the table lists the pipeline's run and the sweep's, their stages and jobs nested inside
        assert "dvc repro" in table and "sweep method=ehil,bc" in table, table[:2000]
        parent = online.data.tags["mlflow.parentRunId"]
        stages = _text(render_page(f"{base}/#/experiments/{exp}/runs/{parent}", wait_ms=20000))
        assert "dvc repro" in stages and "online.success.ehil.overall.rate" in stages, stages[:2000]
        page = _text(render_page(f"{base}/#/experiments/{exp}/runs/{online.info.run_id}", wait_ms=20000))
        assert "success.ehil.overall.rate" in page and "Duration" in page, page[:2000]
        files = _text(render_page(f"{base}/#/experiments/{exp}/runs/{online.info.run_id}/artifacts", wait_ms=20000))
        assert "trials.csv" in files and "online_success.png" in files and "videos" in files, files[:2000]
        models = _text(render_page(f"{base}/#/models", wait_ms=20000))
        assert "ehil-pouring" in models, models[:2000]
        versions = _text(render_page(f"{base}/#/models/ehil-pouring", wait_ms=20000))
        assert "Version 1" in versions, versions[:2000]
        per_method = {r.data.tags["method"]: r for r in
                      client.search_runs([exp], f"tags.`mlflow.parentRunId` = '{online.info.run_id}'")}
        ids = [per_method["ehil"].info.run_id, per_method["bc"].info.run_id]
        url = f"{base}/#/compare-runs?runs=[{','.join(chr(34) + i + chr(34) for i in ids)}]&experiments=[\"{exp}\"]"
        dom = render_page(url.replace('"', "%22"), wait_ms=20000)
        chart = _text(dom)
        assert 'class="main-svg"' in dom, "no chart drawn"  # plotly's parallel coordinates
        assert "Comparing 2 Runs" in chart and "Run Name: ehil bc" in chart, chart[:2000]
        # the chart (plotly's parallel coordinates) plots a figure both runs have: a success figure
        assert re.search(r"Metrics: success\.(seen|unseen|overall)\.", chart), chart[:2000]
    finally:
        server.terminate()
        server.wait(timeout=30)


def test_dvc_plots_show_draws_every_plot_offline(repro, render_page):
    """`dvc plots show` writes a page that draws every plot with no network (Vega inlined in the
    project's page template), the PNG figures included, EHIL and BC told apart by colour; DVC's
    own page, which loads Vega from a CDN, draws nothing here."""
    import re

    proj, env, run, dvc = repro
    res = run(*dvc, "plots", "show", "-o", "page")
    assert res.returncode == 0, res.stderr
    dom = render_page(proj / "page/index.html", wait_ms=15000)
    drawn = dict(re.findall(r'data-([a-z-]+)="(\d+)"', dom[dom.index('id="ehil-plots-drawn"'):].split(">")[0]))
    # DVC collects the plots of both pipelines, the product's and (run above) the laboratory's
    pipelines = [yaml.safe_load((proj / f).read_text()) for f in ("dvc.yaml", "research/dvc.yaml")]
    data_plots = [p for d in pipelines for st in d["stages"].values() for p in st.get("plots", [])]
    images = [i for d in pipelines for i in d["plots"]]
    assert int(drawn["vega"]) == len(data_plots) and drawn["vega-drawn"] == drawn["vega"], dom[-3000:]
    assert int(drawn["images"]) == len(images) and drawn["images-loaded"] == drawn["images"], dom[-3000:]
    page = (proj / "page/index.html").read_text()
    online = page[page.index('id = "plots_online_success_csv"'):]
    spec = json.loads(re.search(r"var spec = (\{.*?\});\n", online).group(1))
    assert spec["spec"]["layer"][0]["encoding"]["color"]["field"] == "method"  # one colour per method
    assert {r["method"] for r in spec["data"]["values"]} >= {"ehil", "bc"}
    per_scene = page[page.index('id = "plots_offline_per_scene_csv"'):]
    assert '"type": "bar"' in per_scene.split("</script>")[0]  # scenes as bars, not a line
    # DVC's own page: Vega from a CDN, which is not there offline
    run(*dvc, "config", "--unset", "plots.html_template")
    try:
        res = run(*dvc, "plots", "show", "-o", "page_cdn")
        assert res.returncode == 0, res.stderr
        assert "cdn.jsdelivr.net" in (proj / "page_cdn/index.html").read_text()
        assert "<canvas" not in render_page(proj / "page_cdn/index.html", wait_ms=15000), "the test cannot tell"
    finally:
        run(*dvc, "config", "plots.html_template", "plots.html")


def _commit(proj, run):
    shutil.copy(ROOT / ".gitignore", proj / ".gitignore")
    for cmd in (["git", "add", "-A"], ["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "pipeline",
                                        "--allow-empty"]):
        res = run(*cmd)
        assert res.returncode == 0, res.stderr


def test_dvc_push_and_pull_share_the_pipeline_through_a_remote(repro, tmp_path):
    """A team's second machine: `git clone` and `dvc pull` from a remote (a local folder here; S3
    or SSH in the README) give the data, networks and bundle, and `dvc status` finds nothing to rerun."""
    proj, env, run, dvc = repro
    remote = tmp_path / "remote"
    for cmd in ([*dvc, "remote", "add", "-d", "team", str(remote)], ):
        assert run(*cmd).returncode == 0
    _commit(proj, run)
    pushed = run(*dvc, "push")
    assert pushed.returncode == 0, pushed.stderr
    assert any(remote.rglob("*")), "nothing reached the remote"
    clone = tmp_path / "clone"
    assert subprocess.run(["git", "clone", "-q", str(proj), str(clone)], capture_output=True).returncode == 0
    assert not (clone / "models").exists() and not (clone / "bundle").exists()  # git holds neither
    pulled = subprocess.run([*dvc, "pull"], cwd=clone, env=env, capture_output=True, text=True)
    assert pulled.returncode == 0, pulled.stderr[-3000:]
    assert (clone / "bundle/manifest.json").read_bytes() == (proj / "bundle/manifest.json").read_bytes()
    assert (clone / "models/state/model.pt").read_bytes() == (proj / "models/state/model.pt").read_bytes()
    status = subprocess.run([*dvc, "status"], cwd=clone, env=env, capture_output=True, text=True)
    assert "up to date" in status.stdout, status.stdout[-3000:]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _mlflow_server(proj, env, *args):
    """`mlflow server` on loopback, started and answering; returns (process, base URL)."""
    import time
    import urllib.request

    port = _free_port()
    server = subprocess.Popen([sys.executable, "-m", "mlflow", "server", "--host", "127.0.0.1", "--port", str(port),
                               "--workers", "1", *args], cwd=proj, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{port}"
    for _ in range(240):
        try:
            urllib.request.urlopen(base + "/health", timeout=5)
            return server, base
        except OSError:
            time.sleep(1)
    server.terminate()
    pytest.fail("mlflow server did not answer in 4 minutes")


@pytest.mark.slow
def test_a_tracking_server_with_proxied_artefacts_gets_a_stage_run_from_the_uri_alone(repro, tmp_path):
    """`mlflow server --artifacts-destination` on loopback: a stage run with only
    MLFLOW_TRACKING_URI set lands on the server, its artefacts uploaded through it
    (mlflow-artifacts:/), stored where the server keeps them, and downloadable back."""
    from mlflow.tracking import MlflowClient

    proj, env, run, _ = repro
    store = tmp_path / "server-artifacts"
    server, base = _mlflow_server(proj, env, "--backend-store-uri", f"sqlite:///{tmp_path / 'server.db'}",
                                  "--artifacts-destination", str(store))
    try:
        staged = subprocess.run([sys.executable, "pipelines/tune_lambda.py"], cwd=proj, capture_output=True, text=True,
                                env={**env, "MLFLOW_TRACKING_URI": base})
        assert staged.returncode == 0, staged.stderr[-3000:]
        client = MlflowClient(tracking_uri=base)
        exp = client.get_experiment_by_name("ehil")
        assert exp.artifact_location.startswith("mlflow-artifacts:")  # proxied, not a path on this machine
        runs = client.search_runs([exp.experiment_id], "tags.`dvc.stage` = 'tune_lambda'")
        assert len(runs) == 1 and runs[0].data.metrics["lambda"] in (0.0, 0.2, 0.4)
        assert {"lambda_traces.png", "config.yaml"} <= {a.path for a in client.list_artifacts(runs[0].info.run_id)}
        assert list(store.rglob("lambda_traces.png")), "the server did not store the artefact"
        got = client.download_artifacts(runs[0].info.run_id, "config.yaml", str(tmp_path))
        assert yaml.safe_load(open(got))["profile"] == "smoke"
    finally:
        server.terminate()
        server.wait(timeout=30)
