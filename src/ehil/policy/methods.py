"""The methods, one object each (robomimic's algorithm registry): everything in which EHIL and
the BC baseline differ, from the networks they train to the command they send. The runtime,
the bundle, the evaluations and the sweep ask the method; none of them compares its name.

    method = get_method("ehil")
    method.networks                       # ("phase", "state", "action"): models/<kind>/model.pt
    method.training_stages                # ("train_phase", "train_state", "train_action"), in order
    method.export_modules(models_dir)     # the networks wrapped for the bundle (exported to ONNX)
    method.controller(limits, manifest)   # its control law (Algorithm 2 for EHIL)
    method.views                          # network -> the view of the frame it reads (none listed: the whole frame)
    method.infer(models, inputs)          # the bundle's networks (ONNX Runtime) on the preprocessed frame and views
    method.decide(controller, outputs)    # ... and the command they lead to
    method.predict_offline(nets, frames, samples)  # its predictions for Table III
    method.table3(rows)                   # its columns of Table III
    method.params()                       # its class, networks and controller settings: a run's MLflow params

A variant is configuration, not a subclass: the fill-paced EHIL (``FillPacedEhil``) is one
class, and each of its presets is a ``conf/method/<name>.yaml`` that names its fill network and
lists its rules with every setting (``ehil.policy.rules``). The paper's EHIL and BC, and EHIL
with F2 on the target's view, are classes registered as they are. A bundle's manifest carries
each preset's config (``method_configs``): the runtime builds the method from the manifest alone.

A robot runs a method with numpy, OpenCV and ONNX Runtime alone: what needs torch or pandas
(loading, exporting and evaluating the trained networks) imports them when it is called.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ehil.policy.constraints import SafetyLimits
from ehil.policy.controller import BcController, ChunkController, Decision, EhilController, FillPacedController
from ehil.policy.rules import build_rules, rules_config
from ehil.vocabulary import FPS, PHASE_NAMES, model_path

if TYPE_CHECKING:
    import pandas as pd
    from torch import nn


@dataclass(frozen=True)
class Exported:
    """One network of a method as the bundle holds it."""

    name: str  # phase, state, action, bc: also the bundle's file stem
    module: nn.Module
    example: str  # "image" or "features": what the exported network takes
    outputs: tuple[str, ...]  # its outputs' names, in order
    doc: dict  # the manifest's description of it


class Method:
    """The interface; ``Ehil`` and ``Bc`` implement it."""

    name: str
    networks: tuple[str, ...]
    training_stages: tuple[str, ...]
    classifiers: dict = {}  # label column -> title: what it predicts as classes (confusion matrices)
    ordinal: tuple[str, ...] = ()  # classifiers whose classes are ordered (errors to a neighbour counted)
    label_columns: dict = {}  # classifier -> the label column it predicts, where not named the same
    uses_lambda: bool = False  # whether its control law reads B(.)'s lambda (tuned by stage tune_lambda)
    views: dict = {}  # network -> the named view (a crop of the frame, the manifest's "views") it reads
    controller_class: type | None = None  # the class of its control law (``controller`` builds one)
    laboratory: bool = False  # its networks are trained by the laboratory's pipeline (research/dvc.yaml) alone
    takes_goal: bool = False  # whether it can pour a goal volume (Table V: EHIL's s_goal); BC and ACT fill up

    def params(self) -> dict:
        """What sets it apart beyond its name, as MLflow params: a run of it logs these (evaluate_online's
        run of each method, a sweep's job), so MLflow's compare view lists how the methods differ."""
        return {"method.class": type(self).__name__, "method.networks": ",".join(self.networks),
                "method.controller": getattr(self.controller_class, "__name__", "")}

    def load_networks(self, models_dir) -> dict:
        """kind -> (network in eval mode, its saved document)."""
        from ehil.models import io  # torch: not on the robot (see the module's doc)

        return {kind: io.load(model_path(models_dir, kind)) for kind in self.networks}

    def export_modules(self, models_dir) -> tuple[list[Exported], dict]:
        raise NotImplementedError

    def controller(self, limits: SafetyLimits, manifest: dict, lam: float | None = None):
        raise NotImplementedError

    def infer(self, models: dict, inputs: dict) -> dict:
        """The raw outputs of the bundle's networks (name -> callable returning its outputs as numpy
        arrays) for one frame: ``inputs["frame"]`` the preprocessed whole frame (1 x 3 x H x W
        float32) and ``inputs[view]`` each of the method's ``views``, preprocessed the same way."""
        raise NotImplementedError

    def decide(self, controller, outputs: dict) -> Decision:
        raise NotImplementedError

    def prepare_labels(self, labels: pd.DataFrame, nets: dict, dataset_dir=None) -> pd.DataFrame:
        """Targets that need every frame of a pour (or the dataset's index: ``dataset_dir``), added
        before the frames are subsampled."""
        return labels

    def predict_offline(self, nets: dict, frames: dict, samples) -> dict:
        """Its predictions on the dataset's ``samples``: ``frames["frame"]`` the whole frames and
        ``frames[view]`` each of its views (memory-mapped, indexed by sample)."""
        raise NotImplementedError

    def table3(self, rows: pd.DataFrame, nets: dict) -> dict:
        """Its columns of Table III over one split's rows (with its predictions)."""
        raise NotImplementedError

    def per_scene(self, rows: pd.DataFrame, nets: dict) -> dict:
        """The same for one scene's test rows."""
        raise NotImplementedError

    def class_names(self, kind: str, nets: dict) -> list[str]:
        """The class names of one of its ``classifiers`` (the axes of its confusion matrix)."""
        raise NotImplementedError

    def trial_fields(self, controller, trace: pd.DataFrame) -> dict:
        """What a closed-loop trial's record says of the method (lambda, goal state, states visited)."""
        return {"lambda": None, "s_goal": None, "states_visited": ""}

    def manifest_problems(self, manifest: dict) -> list[str]:
        """What is wrong with the bundle manifest's fields that only this method reads, each naming
        its field (the bundle's loader refuses the bundle with them)."""
        return []


class Ehil(Method):
    """The paper's EHIL: F1 the phase, F2 the state (initialised from F1), F3 omega from F2's
    frozen f(.); online, B(.) with lambda, M(.) and Algorithm 2."""

    name = "ehil"
    networks = ("phase", "state", "action")
    training_stages = ("train_phase", "train_state", "train_action")
    classifiers = {"phase": "F1 phases", "state": "F2 states"}
    ordinal = ("state",)
    uses_lambda = True
    takes_goal = True
    controller_class = EhilController

    def export_modules(self, models_dir):
        from ehil.models.heads import Probabilities, Scaled, StateAndFeatures  # torch, as above

        nets = self.load_networks(models_dir)
        (phase_net, _), (state_net, sdoc), (action_net, adoc) = (nets[k] for k in ("phase", "state", "action"))
        n_states, n_features = int(sdoc["n_states"]), state_net.embed_features
        exported = [
            Exported("phase", Probabilities(phase_net), "image", ("p_phase",),
                     {"input": "image batch", "output": f"P(c), {len(PHASE_NAMES)}"}),
            Exported("state", StateAndFeatures(state_net), "image", ("p_state", "features"),
                     {"input": "image batch", "output": f"P(s), {n_states + 2}; f(.), {n_features}"}),
            Exported("action", Scaled(action_net, float(adoc["output_scale"])), "features", ("omega",),
                     {"input": f"f(.), {n_features}", "output": "omega' rad/s"}),
        ]
        return exported, {"n_states": n_states, "n_features": n_features}

    def controller(self, limits, manifest, lam=None):
        return self.controller_class(limits, float(manifest["lambda"] if lam is None else lam),
                                     int(manifest.get("fps", FPS)))

    def infer(self, models, inputs):
        x = inputs["frame"]
        (p_phase,) = models["phase"](x)
        p_state, f = models["state"](x)
        (omega,) = models["action"](f)
        return {"phase_probs": p_phase[0], "state_probs": p_state[0], "omega": float(omega[0])}

    def decide(self, controller, outputs):
        return controller.decide(outputs["phase_probs"], outputs["state_probs"], outputs["omega"])

    def predict_offline(self, nets, frames, samples):
        import torch  # as above

        from ehil.models.inference import predict

        (phase_net, _), (state_net, _), (action_net, adoc) = (nets[k] for k in ("phase", "state", "action"))
        phase_pred = predict(phase_net, frames["frame"], samples).argmax(1)
        feats = torch.from_numpy(predict(state_net, frames["frame"], samples, fn=state_net.embed))  # f(.) once, for F2 and F3
        with torch.no_grad():
            state_pred = state_net.classify(feats).argmax(1).numpy()
            omega_pred = action_net(feats).numpy() * float(adoc["output_scale"])
        return {"phase_pred": phase_pred, "state_pred": state_pred, "omega_pred": omega_pred}

    def action_phases(self, nets) -> list[int]:
        return list(nets["action"][1].get("action_phases", [1, 2]))

    def table3(self, d, nets):
        act = d[d.phase.isin(self.action_phases(nets))]
        return {"hierarchy1_accuracy": float((d.phase_pred == d.phase).mean()),
                "hierarchy2_accuracy": float((d.state_pred == d.state).mean()),
                "hierarchy3_mse": float(((act.omega_pred - act.omega) ** 2).mean()),
                # The spread the MSE is to be read against: predicting the mean scores the variance.
                "omega_variance": float(act.omega.var(ddof=0))}

    def per_scene(self, g, nets):
        return {"phase_accuracy": (g.phase_pred == g.phase).mean(), "state_accuracy": (g.state_pred == g.state).mean(),
                "omega_mse": ((g.omega_pred - g.omega) ** 2)[g.phase.isin(self.action_phases(nets))].mean()}

    def class_names(self, kind: str, nets) -> list[str]:
        return list(PHASE_NAMES) if kind == "phase" else [str(s) for s in range(int(nets["state"][1]["n_states"]) + 2)]

    def trial_fields(self, controller, trace):
        states = [int(s) for s in trace.state.dropna().unique()]
        return {"lambda": controller.lam, "s_goal": controller.s_goal, "states_visited": " ".join(map(str, states))}


# BC network -> the stage that trains it: the paper's BC (the product's), and BC trained on the tilt
# further ahead (the laboratory's, issue 36: laboratory.bc_long_horizon).
BC_NETWORKS = {"bc": "train_bc", "bc_long_horizon": "train_bc_long_horizon"}
BC_ALGORITHM = "bc"  # a method config's ``algorithm`` that builds a Bc on another BC network


class Bc(Method):
    """The behaviour-cloning baseline: one network, pixels to the tilt ``horizon_s`` ahead (its
    document's), which the robot heads for at the pace that reaches it then. The paper's is ``bc``;
    a preset (``conf/method/<name>.yaml``, ``algorithm: bc``) names another BC network, e.g. one
    trained on the tilt further ahead (``bc_long_horizon``)."""

    controller_class = BcController

    def __init__(self, name: str = "bc", network: str = "bc"):
        if network not in BC_NETWORKS:
            raise ValueError(f"method {name}: network {network!r}, expected one of {sorted(BC_NETWORKS)}")
        self.name, self.network = str(name), str(network)
        self.networks = (self.network,)
        self.training_stages = (BC_NETWORKS[self.network],)
        self.laboratory = self.network != "bc"

    @classmethod
    def from_config(cls, cfg) -> "Bc":
        cfg = dict(cfg)
        unknown = sorted(set(cfg) - {"name", "algorithm", "network"})
        if unknown:
            raise ValueError(f"method {cfg.get('name')}: unknown keys {unknown}")
        return cls(cfg["name"], cfg.get("network", "bc"))

    def config(self) -> dict:
        return {"name": self.name, "algorithm": BC_ALGORITHM, "network": self.network}

    def export_modules(self, models_dir):
        from ehil.models.heads import Scaled  # torch, as above

        (bc_net, bdoc), = self.load_networks(models_dir).values()
        horizon_s = float(bdoc.get("horizon_s", 0.0))
        exported = [Exported(self.network, Scaled(bc_net, float(bdoc["output_scale"])), "image", ("theta",),
                             {"input": "image batch", "output": "theta rad, horizon_s ahead", "horizon_s": horizon_s})]
        return exported, {"n_states": int(bdoc["n_states"])}

    def controller(self, limits, manifest, lam=None):
        return self.controller_class(limits, int(manifest.get("fps", FPS)),
                                     float(manifest["models"][self.network].get("horizon_s", 0.0)))

    def infer(self, models, inputs):
        (theta,) = models[self.network](inputs["frame"])
        return {"theta": float(theta[0])}

    def decide(self, controller, outputs):
        return controller.decide(outputs["theta"])

    def prepare_labels(self, labels, nets, dataset_dir=None):
        from ehil.data.label import add_tilt_ahead  # pandas, as above

        # BC's target, the tilt some frames ahead, is looked up on every frame, before subsampling.
        labels["tilt_target"] = add_tilt_ahead(labels, int(nets[self.network][1].get("horizon_frames", 0))).tilt_ahead
        return labels

    def predict_offline(self, nets, frames, samples):
        from ehil.models.inference import predict  # torch, as above

        bc_net, bdoc = nets[self.network]
        return {"tilt_pred": predict(bc_net, frames["frame"], samples) * float(bdoc["output_scale"])}

    def table3(self, d, nets):
        return {"bc_mse": float(((d.tilt_pred - d.tilt_target) ** 2).mean()),
                "theta_variance": float(d.tilt_target.var(ddof=0))}

    def per_scene(self, g, nets):
        return {"bc_mse": ((g.tilt_pred - g.tilt_target) ** 2).mean()}


class Act(Method):
    """The ACT-style baseline (Zhao et al. 2023; LeRobot's ``act``): one network, a frame to the
    tilts of the next ``chunk`` steps; temporal ensembling in the torch-free controller. The
    policy a user would pick today instead of the paper's single-frame BC (issue 36). It reads
    what BC reads (the whole frame, no goal, no robot state: the tilt is in the frame), so the
    two differ in their networks and in chunking alone."""

    name = "act"
    networks = ("act",)
    training_stages = ("train_act",)
    controller_class = ChunkController
    laboratory = True  # trained where the comparison runs (stage train_act, the sweep), not by `dvc repro`

    def export_modules(self, models_dir):
        from ehil.models.heads import Scaled  # torch, as above

        (net, doc), = self.load_networks(models_dir).values()
        exported = [Exported("act", Scaled(net, float(doc["output_scale"])), "image", ("tilts",),
                             {"input": "image batch", "output": f"theta rad of the next {int(doc['chunk'])} steps",
                              "chunk": int(doc["chunk"]), "ensemble_m": float(doc["ensemble_m"]),
                              "lead": int(doc.get("lead", 1))})]
        return exported, {"n_states": int(doc["n_states"])}

    def controller(self, limits, manifest, lam=None):
        doc = manifest["models"]["act"]
        return self.controller_class(limits, int(manifest.get("fps", FPS)), int(doc["chunk"]), float(doc["ensemble_m"]),
                                     int(doc.get("lead", 1)))

    def infer(self, models, inputs):
        (tilts,) = models["act"](inputs["frame"])
        return {"tilts": tilts[0]}

    def decide(self, controller, outputs):
        return controller.decide(outputs["tilts"])

    def prepare_labels(self, labels, nets, dataset_dir=None):
        from ehil.data.label import add_tilt_chunk  # pandas, as above

        return add_tilt_chunk(labels, int(nets["act"][1]["chunk"]))

    def predict_offline(self, nets, frames, samples):
        from ehil.models.inference import predict  # torch, as above

        net, doc = nets["act"]
        tilts = predict(net, frames["frame"], samples) * float(doc["output_scale"])
        return {f"act_pred_{j}": tilts[:, j - 1] for j in range(1, int(doc["chunk"]) + 1)}

    def _errors(self, d, nets):
        from ehil.data.label import chunk_columns  # pandas, as above

        truth = chunk_columns(int(nets["act"][1]["chunk"]))
        pred = [c.replace("tilt_ahead_", "act_pred_") for c in truth]
        return d[pred].to_numpy() - d[truth].to_numpy(), d[truth[0]]

    def table3(self, d, nets):
        err, first = self._errors(d, nets)
        return {"act_mse": float((err ** 2).mean()), "act_next_mse": float((err[:, 0] ** 2).mean()),
                "theta_variance": float(first.var(ddof=0))}

    def per_scene(self, g, nets):
        err, _ = self._errors(g, nets)
        return {"act_mse": float((err ** 2).mean())}

    def manifest_problems(self, manifest):
        doc = manifest.get("models", {}).get("act", {})
        chunk, m, lead = doc.get("chunk"), doc.get("ensemble_m"), doc.get("lead", 1)
        problems = []
        if not isinstance(chunk, int) or chunk < 1:
            problems.append(f"models.act.chunk: {chunk!r} is not a positive integer")
            chunk = 1
        if not isinstance(m, (int, float)) or not math.isfinite(m):
            problems.append(f"models.act.ensemble_m: {m!r} is not a finite number")
        if not isinstance(lead, int) or not 1 <= lead <= chunk:
            problems.append(f"models.act.lead: {lead!r} is not a step of the chunk (1..chunk)")
        return problems


def load_view_network(models_dir, folder: str, stage: str):
    """A network that reads a view (``models/<folder>``): (network, its document, the view it
    names); one whose document names no view fails, naming the folder and the stage that trains it."""
    from ehil.models import io  # torch, as above

    net, doc = io.load(model_path(models_dir, folder))
    view = doc.get("view")
    if not view:
        raise ValueError(f"{models_dir}/{folder}: the network's document names no view (train it with stage {stage})")
    return net, doc, view


def view_manifest(view: dict) -> dict:
    """The manifest's ``views`` entry of a network's view: its box and resolution, by name."""
    return {view["name"]: {"box": view["box"], "resize": view["resize"]}}


class EhilTargetView(Ehil):
    """EHIL whose state comes from an F2 that reads the target's view: the target's region of the
    frame (``data.target_view``: a box from the fixed camera's calibration) at about the camera's
    own resolution, instead of the whole frame at the networks' 128x96. Issue 12's diagnosis: the
    last tenth of a bowl's fill is under a pixel at 128x96 and F2 sees "slowing down" late there.
    Everything else is the paper's EHIL: F1's phase, F3 on the paper's F2's f(.), B(.) with the
    same lambda, M(.) and Algorithm 2."""

    name = "ehil_target_view"
    networks = ("phase", "state", "action", "state_target")
    training_stages = (*Ehil.training_stages, "train_state_target")
    views = {"state_target": "target"}

    def export_modules(self, models_dir):
        from ehil.models.heads import Probabilities  # torch, as above

        exported, info = super().export_modules(models_dir)
        net, doc, view = load_view_network(models_dir, "state_target", "train_state_target")
        exported.append(Exported("state_target", Probabilities(net), view["name"], ("p_state",),
                                 {"input": f"view {view['name']!r} batch", "output": f"P(s), {info['n_states'] + 2}",
                                  "view": view["name"]}))
        return exported, {**info, "views": view_manifest(view)}

    def infer(self, models, inputs):
        out = super().infer(models, inputs)  # F1's phase; F3's omega on the paper's F2's f(.)
        (p_state,) = models["state_target"](inputs["target"])
        return {**out, "state_probs": p_state[0]}

    # Offline it adds its own F2's column, state_target_pred, and Table III's row for it; F1 and F3
    # are the paper's EHIL's (evaluated as "ehil" beside it).
    def predict_offline(self, nets, frames, samples):
        from ehil.models.inference import predict  # torch, as above

        return {"state_target_pred": predict(nets["state_target"][0], frames["target"], samples).argmax(1)}

    def table3(self, d, nets):
        return {"hierarchy2_target_view_accuracy": float((d.state_target_pred == d.state).mean())}

    def per_scene(self, g, nets):
        return {"state_target_accuracy": (g.state_target_pred == g.state).mean()}

    classifiers = {"state_target": "F2 states from the target's view"}
    ordinal = ("state_target",)
    label_columns = {"state_target": "state"}

    def class_names(self, kind, nets):
        return [str(s) for s in range(int(nets["state_target"][1]["n_states"]) + 2)]


# Fill network -> the stages that train it, after the paper's EHIL's: train_fill starts from the
# target-view F2 (it already reads the fill there); each round of data aggregation (DAgger) rolls
# out its preset (``train.<network>.rollouts.method``) on the network before it and trains on what
# that preset visited.
FILL_NETWORKS = {
    "fill": ("train_state_target", "train_fill"),
    "fill_dagger": ("train_state_target", "train_fill", "aggregate_fill", "train_fill_dagger"),
    "fill_dagger2": ("train_state_target", "train_fill", "aggregate_fill", "train_fill_dagger", "aggregate_fill2",
                     "train_fill_dagger2"),
    "fill_dagger3": ("train_state_target", "train_fill", "aggregate_fill", "train_fill_dagger", "aggregate_fill2",
                     "train_fill_dagger2", "aggregate_fill3", "train_fill_dagger3"),
    "fill_dagger4": ("train_state_target", "train_fill", "aggregate_fill", "train_fill_dagger", "aggregate_fill2",
                     "train_fill_dagger2", "aggregate_fill3", "train_fill_dagger3", "aggregate_fill4",
                     "train_fill_dagger4"),
    "fill_dagger5": ("train_state_target", "train_fill", "aggregate_fill", "train_fill_dagger", "aggregate_fill2",
                     "train_fill_dagger2", "aggregate_fill3", "train_fill_dagger3", "aggregate_fill4",
                     "train_fill_dagger4", "aggregate_fill5", "train_fill_dagger5"),
}

ALGORITHM = "fill_paced_ehil"  # a method config's ``algorithm`` that builds a FillPacedEhil
DEMONSTRATORS = "demonstrators.json"  # the label stage's statistics of where the operators slowed down


def read_demonstrators(labels_dir, required: bool = True) -> dict | None:
    """Where the demonstrators slowed down (``retreat_fill``) and what arrived after (``overshoot``):
    the label stage's ``demonstrators.json``, which the fill-paced presets' stops read (None, if not
    ``required``, where recordings without the target's volume left none)."""
    import json

    path = Path(labels_dir) / DEMONSTRATORS
    if not path.is_file():
        if not required:
            return None
        raise FileNotFoundError(f"{path}: missing (the label stage writes it when the recordings have the target's "
                                f"volume, gt_target_ml; the fill-paced methods stop by it)")
    doc = json.loads(path.read_text())
    for key in ("retreat_fill", "overshoot", "episodes"):
        if not isinstance(doc.get(key), (int, float)) or isinstance(doc.get(key), bool):
            raise ValueError(f"{path}: field {key!r} is {doc.get(key)!r}, expected a number")
    return doc


class FillPacedEhil(Ehil):
    """The paper's EHIL with a fill network that reads the target's fill V / V_all from its view
    (``data.target_view``), and a controller (``FillPacedController``) that runs an ordered list of
    rules on that reading before Algorithm 2 (``ehil.policy.rules``). Issue 12's diagnosis: F1 and
    F2 learned "slowing down" from frames of an operator already slowing (the cup tilting back, the
    stream thinning), which the robot shows only after they fire, so in the closed loop they fire
    late and bowls overflow. The fill is what the operator slowed down for, and it looks the same
    whoever pours. F1, F2, F3 on f(.), B(.) with the same lambda and M(.) are the paper's.

    One class, many presets: ``conf/method/<name>.yaml`` names the fill network and lists the rules
    with every setting (``docs/fill_controller.md`` tells what each fixed). The shipped method is
    the preset ``ehil_fill_tilt_on``."""

    uses_lambda = True
    controller_class = FillPacedController
    classifiers = {}  # the paper's F1 and F2, drawn once, as ehil's
    ordinal = ()

    def __init__(self, name: str, fill_network: str, rules):
        if fill_network not in FILL_NETWORKS:
            raise ValueError(f"method {name}: fill_network {fill_network!r}, expected one of {sorted(FILL_NETWORKS)}")
        try:
            self.rules = build_rules(rules)
        except ValueError as e:
            raise ValueError(f"method {name}: {e}") from None
        self.name, self.fill_network = str(name), str(fill_network)
        self.networks = (*Ehil.networks, self.fill_network)
        self.training_stages = (*Ehil.training_stages, *FILL_NETWORKS[self.fill_network])
        self.views = {self.fill_network: "target"}

    @classmethod
    def from_config(cls, cfg) -> "FillPacedEhil":
        """From a method's config (``conf/method/<name>.yaml``, or the manifest's ``method_configs``)."""
        cfg = dict(cfg)
        unknown = sorted(set(cfg) - {"name", "algorithm", "fill_network", "rules"})
        if unknown:
            raise ValueError(f"method {cfg.get('name')}: unknown keys {unknown}")
        return cls(cfg["name"], cfg["fill_network"], cfg.get("rules") or {})

    def config(self) -> dict:
        """Its config, as ``from_config`` reads it (what the bundle's manifest carries)."""
        return {"name": self.name, "algorithm": ALGORITHM, "fill_network": self.fill_network,
                "rules": rules_config(self.rules)}

    def params(self) -> dict:
        return {"method.class": type(self).__name__, "method.networks": ",".join(self.networks),
                "method.controller": self.controller_class.__name__, "method.fill_network": self.fill_network,
                "method.rules": ",".join(r.name for r in self.rules),
                **{f"method.rules.{r.name}.{k}": v for r in self.rules for k, v in r.settings().items()}}

    def export_modules(self, models_dir):
        exported, info = super().export_modules(models_dir)
        stage = self.training_stages[-1]
        net, doc, view = load_view_network(models_dir, self.fill_network, stage)
        exported.append(Exported(self.fill_network, net, view["name"], ("fill",), {
            "input": f"view {view['name']!r} batch", "output": "the target's fill V / V_all", "view": view["name"]}))
        return exported, {**info, "views": view_manifest(view)}

    def manifest_problems(self, manifest):
        d = manifest.get("demonstrators")
        if not isinstance(d, dict):
            return [f"field 'demonstrators' is missing (where the operators slowed down: the label stage's "
                    f"{DEMONSTRATORS}; method {self.name} stops by it)"]
        problems = []
        for key, low in (("retreat_fill", "0 < "), ("overshoot", "0 <= ")):
            v = d.get(key)
            number = isinstance(v, (int, float)) and not isinstance(v, bool) and v == v
            if not number or not (0 < v <= 1 if key == "retreat_fill" else 0 <= v <= 1):
                problems.append(f"field 'demonstrators.{key}' is {v!r}, expected a fraction of the capacity, {low}x <= 1")
        if not problems and d["overshoot"] >= d["retreat_fill"]:
            problems.append(f"field 'demonstrators.overshoot' is {d['overshoot']!r}, expected less than retreat_fill "
                            f"{d['retreat_fill']!r}")
        return problems

    def controller(self, limits, manifest, lam=None):
        d = manifest["demonstrators"]
        return self.controller_class(limits, float(manifest["lambda"] if lam is None else lam),
                                     int(manifest.get("fps", FPS)), retreat_fill=float(d["retreat_fill"]),
                                     overshoot=float(d["overshoot"]), rules=self.rules)

    def infer(self, models, inputs):
        out = super().infer(models, inputs)
        (fill,) = models[self.fill_network](inputs[self.views[self.fill_network]])
        return {**out, "fill": float(fill[0])}

    def decide(self, controller, outputs):
        return controller.decide(outputs["phase_probs"], outputs["state_probs"], outputs["omega"], outputs["fill"])

    # Offline it adds the fill network's column, <fill_network>_pred, and its errors in Table III's rows;
    # F1, F2 and F3 are the paper's EHIL's (evaluated as "ehil" beside it).
    def prepare_labels(self, labels, nets, dataset_dir=None):
        from ehil.data.label import fill_fractions  # pandas, as above

        if dataset_dir is None:
            raise ValueError("ehil_fill_stop: the dataset's folder is needed for the fill of every frame")
        labels["fill"] = fill_fractions(dataset_dir).reindex(labels["sample"]).to_numpy()
        return labels

    def predict_offline(self, nets, frames, samples):
        from ehil.models.inference import predict  # torch, as above

        net = self.fill_network
        return {f"{net}_pred": predict(nets[net][0], frames[self.views[net]], samples)}

    def table3(self, d, nets):
        net = self.fill_network
        pred, top = d[f"{net}_pred"], d.fill >= 0.8
        return {f"{net}_mae": float((pred - d.fill).abs().mean()),
                f"{net}_mae_above_80pct": float((pred[top] - d.fill[top]).abs().mean()) if top.any() else float("nan")}

    def per_scene(self, g, nets):
        net = self.fill_network
        pred, top = g[f"{net}_pred"], g.fill >= 0.8
        return {f"{net}_mae_above_80pct": (pred[top] - g.fill[top]).abs().mean() if top.any() else float("nan")}


METHODS: dict[str, Method] = {}


def register(method: Method) -> Method:
    """Make a method (or a variant) known by its name: the config's ``method.name``."""
    if method.name in METHODS:
        raise ValueError(f"a method named {method.name!r} is already registered")
    METHODS[method.name] = method
    return method


register(Ehil())
register(Bc())
register(EhilTargetView())
register(Act())



def networks_of(methods) -> list[str]:
    """The networks the methods run on, each once, in order (a variant shares its base method's)."""
    return list(dict.fromkeys(kind for m in methods for kind in get_method(m).networks))


def view_datasets(cfg, methods) -> dict:
    """View name -> the folder of its ingested frames (``data.<view>_view.out_dir``), for the views
    the methods' networks read."""
    return {v: str(cfg.data[f"{v}_view"].out_dir) for m in methods for v in get_method(m).views.values()}


def preset_path(name: str, conf_dir=None) -> Path:
    """Where a preset of the fill-paced EHIL is written: ``conf/method/<name>.yaml``."""
    from ehil.config import repo_root

    return Path(conf_dir or repo_root() / "conf") / "method" / f"{name}.yaml"


def method_from_config(cfg) -> Method:
    """The method a config describes (``conf/method/<name>.yaml``, a config's ``method`` node, or a
    bundle manifest's ``method_configs`` entry): a preset of the fill-paced EHIL builds one; the
    paper's methods are named alone."""
    cfg = dict(cfg)
    if cfg.get("algorithm") == ALGORITHM:
        return FillPacedEhil.from_config(cfg)
    if cfg.get("algorithm") == BC_ALGORITHM:
        return Bc.from_config(cfg)
    if cfg.get("name") not in METHODS:
        raise ValueError(f"method {cfg.get('name')!r}: not a registered method and no algorithm {ALGORITHM!r} "
                         f"(expected one of {sorted(METHODS)} or a preset)")
    return METHODS[cfg["name"]]


def _load_preset(path: Path) -> Method:
    """A preset's method, read once per version of its file (trial planning asks for it per trial)."""
    return _read_preset(path, path.stat().st_mtime_ns)


@functools.lru_cache(maxsize=64)
def _read_preset(path: Path, _mtime_ns: int) -> Method:
    import yaml

    try:
        cfg = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: not YAML ({e})") from None
    if cfg.get("name") != path.stem:
        raise ValueError(f"{path}: field 'name' is {cfg.get('name')!r}, expected {path.stem!r} (the file's name)")
    try:
        return method_from_config(cfg)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def configure(cfg) -> Method:
    """Make the config's method (``cfg.method``, with every override a run was given) the one its
    name means in this process, in place of its preset file: a stage that reads params.yaml
    evaluates and exports the settings `dvc exp run -S method.rules...` set."""
    from ehil.config import to_dict

    method = method_from_config(to_dict(cfg.method))
    if isinstance(method, FillPacedEhil):
        use(method)
    return method


def use(method: "FillPacedEhil") -> "FillPacedEhil":
    """Make ``method`` the one its name means in this process (a run's configured preset, or a
    variant the laboratory builds, e.g. a rule left out): trial planning, export and the bundle's
    manifest then carry its settings, and workers build it from the manifest."""
    if not isinstance(method, FillPacedEhil):
        raise TypeError(f"method {getattr(method, 'name', method)!r}: only a fill-paced EHIL is configured; "
                        "the paper's methods are registered")
    _CONFIGURED[method.name] = method
    return method


_CONFIGURED: dict[str, Method] = {}


def get_method(name) -> Method:
    """The method of this name: the paper's (registered above), the config's (``configure``), or a
    preset of the fill-paced EHIL (``conf/method/<name>.yaml``). A Method passes through."""
    if isinstance(name, Method):
        return name
    name = str(name)
    if name in METHODS:
        return METHODS[name]
    if name in _CONFIGURED:
        return _CONFIGURED[name]
    path = preset_path(name)
    if path.is_file():
        return _load_preset(path)
    raise ValueError(f"method {name!r}: expected one of {known_methods(laboratory=True)}")


def known_methods(conf_dir=None, laboratory: bool = False) -> list[str]:
    """The methods' names: the paper's (in their order) and every preset in ``conf/method``, by fill
    network (train_fill's first, then the rounds') and then by name; with ``laboratory`` also the
    methods whose networks only the laboratory trains (the ACT-style baseline)."""
    folder = preset_path("x", conf_dir).parent
    names = {p.stem for p in folder.glob("*.yaml")} if folder.is_dir() else set()
    configs = {}
    for name in sorted((names | set(_CONFIGURED)) - set(METHODS)):
        m = _CONFIGURED.get(name) or _load_preset(folder / f"{name}.yaml")
        if m.laboratory and not laboratory:
            continue
        paced = isinstance(m, FillPacedEhil)  # the fill-paced presets by fill network, then the others
        configs[name] = list(FILL_NETWORKS).index(m.fill_network) if paced else len(FILL_NETWORKS)
    paper = [n for n, m in METHODS.items() if laboratory or not m.laboratory]
    return [*paper, *sorted(configs, key=lambda n: (configs[n], n))]
