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

A variant is a configuration of a method: a subclass (or the same class with other
constructor arguments) registered under its own name with ``register``, and a
``conf/method/<name>.yaml`` naming it. The paper's EHIL and BC stay registered as they are.

A robot runs a method with numpy, OpenCV and ONNX Runtime alone: what needs torch or pandas
(loading, exporting and evaluating the trained networks) imports them when it is called.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ehil.policy.constraints import SafetyLimits
from ehil.policy.controller import BcController, Decision, EhilController, FillPacedController, FillStopController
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
    controller_settings: dict = {}  # a variant's own settings of its controller_class

    def params(self) -> dict:
        """What sets it apart beyond its name, as MLflow params: a run of it logs these (evaluate_online's
        run of each method, a sweep's job), so MLflow's compare view lists how the variants differ."""
        return {"method.class": type(self).__name__, "method.networks": ",".join(self.networks),
                "method.controller": getattr(self.controller_class, "__name__", ""),
                **{f"method.controller.{k}": v for k, v in self.controller_settings.items()}}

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


class Bc(Method):
    """The behaviour-cloning baseline: one network, pixels to the tilt ``horizon_s`` ahead."""

    name = "bc"
    networks = ("bc",)
    training_stages = ("train_bc",)
    controller_class = BcController

    def export_modules(self, models_dir):
        from ehil.models.heads import Scaled  # torch, as above

        (bc_net, bdoc), = self.load_networks(models_dir).values()
        horizon_s = float(bdoc.get("horizon_s", 0.0))
        exported = [Exported("bc", Scaled(bc_net, float(bdoc["output_scale"])), "image", ("theta",),
                             {"input": "image batch", "output": "theta rad, horizon_s ahead", "horizon_s": horizon_s})]
        return exported, {"n_states": int(bdoc["n_states"])}

    def controller(self, limits, manifest, lam=None):
        return self.controller_class(limits, int(manifest.get("fps", FPS)),
                                     float(manifest["models"]["bc"].get("horizon_s", 0.0)))

    def infer(self, models, inputs):
        (theta,) = models["bc"](inputs["frame"])
        return {"theta": float(theta[0])}

    def decide(self, controller, outputs):
        return controller.decide(outputs["theta"])

    def prepare_labels(self, labels, nets, dataset_dir=None):
        from ehil.data.label import add_tilt_ahead  # pandas, as above

        # BC's target, the tilt some frames ahead, is looked up on every frame, before subsampling.
        labels["tilt_target"] = add_tilt_ahead(labels, int(nets["bc"][1].get("horizon_frames", 0))).tilt_ahead
        return labels

    def predict_offline(self, nets, frames, samples):
        from ehil.models.inference import predict  # torch, as above

        bc_net, bdoc = nets["bc"]
        return {"tilt_pred": predict(bc_net, frames["frame"], samples) * float(bdoc["output_scale"])}

    def table3(self, d, nets):
        return {"bc_mse": float(((d.tilt_pred - d.tilt_target) ** 2).mean()),
                "theta_variance": float(d.tilt_target.var(ddof=0))}

    def per_scene(self, g, nets):
        return {"bc_mse": ((g.tilt_pred - g.tilt_target) ** 2).mean()}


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


class EhilFillStop(Ehil):
    """The paper's EHIL with a stop read from the fill: a fill network reads the target's fill
    V / V_all from the target's view (``data.target_view``) and, while pouring, moves the phase to
    slowing down once the target is as full as the demonstrators' was when they began to slow
    down (``FillStopController``). Issue 12's diagnosis: F1 and F2 learned "slowing down" from
    frames of an operator already slowing (the cup tilting back, the stream thinning), which the
    robot shows only after they fire, so in the closed loop they fire late and bowls overflow.
    The fill is what the operator slowed down for, and it looks the same whoever pours.
    F1, F2, F3 on f(.), B(.) with the same lambda, M(.) and the rest of Algorithm 2 are the paper's."""

    name = "ehil_fill_stop"
    fill_network = "fill"  # models/<fill_network>: which fill network reads the fill (also its bundle file's stem)
    networks = (*Ehil.networks, "fill")
    training_stages = (*Ehil.training_stages, "train_state_target", "train_fill")  # fill starts from state_target
    views = {"fill": "target"}

    def export_modules(self, models_dir):
        exported, info = super().export_modules(models_dir)
        net, doc, view = load_view_network(models_dir, self.fill_network, self.training_stages[-1])
        exported.append(Exported(self.fill_network, net, view["name"], ("fill",), {
            "input": f"view {view['name']!r} batch", "output": "the target's fill V / V_all", "view": view["name"],
            "retreat_fill": float(doc["retreat_fill"]), "overshoot": float(doc["overshoot"]),
            "consecutive_frames": int(doc["consecutive_frames"])}))
        return exported, {**info, "views": view_manifest(view)}

    def manifest_problems(self, manifest):
        field = f"models.{self.fill_network}"
        f = (manifest.get("models") or {}).get(self.fill_network)
        if not isinstance(f, dict):
            return [f"field '{field}' is missing (the fill network's description)"]
        problems = []
        for key, low in (("retreat_fill", "0 < "), ("overshoot", "0 <= ")):
            v = f.get(key)
            number = isinstance(v, (int, float)) and not isinstance(v, bool) and v == v
            if not number or not (0 < v <= 1 if key == "retreat_fill" else 0 <= v <= 1):
                problems.append(f"field '{field}.{key}' is {v!r}, expected a fraction of the capacity, {low}x <= 1")
        n = f.get("consecutive_frames")
        if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= 25:
            problems.append(f"field '{field}.consecutive_frames' is {n!r}, expected 1 to 25 frames")
        if not problems and f["overshoot"] >= f["retreat_fill"]:
            problems.append(f"field '{field}.overshoot' is {f['overshoot']!r}, expected less than retreat_fill "
                            f"{f['retreat_fill']!r}")
        return problems

    controller_class = FillStopController

    def controller(self, limits, manifest, lam=None):
        f = manifest["models"][self.fill_network]
        return self.controller_class(limits, float(manifest["lambda"] if lam is None else lam),
                                     int(manifest.get("fps", FPS)), retreat_fill=float(f["retreat_fill"]),
                                     overshoot=float(f["overshoot"]), frames=int(f["consecutive_frames"]),
                                     **self.controller_settings)

    def infer(self, models, inputs):
        out = super().infer(models, inputs)
        (fill,) = models[self.fill_network](inputs[self.views[self.fill_network]])
        return {**out, "fill": float(fill[0])}

    def decide(self, controller, outputs):
        return controller.decide(outputs["phase_probs"], outputs["state_probs"], outputs["omega"], outputs["fill"])

    # Offline it adds the fill network's column, fill_pred, and its errors in Table III's rows;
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

    classifiers = {}  # the paper's F1 and F2, drawn once, as ehil's
    ordinal = ()




class EhilFillDagger(EhilFillStop):
    """``ehil_fill_stop`` with its fill network after one round of data aggregation (DAgger): stage
    aggregate_fill runs ehil_fill_stop on the training scenes and keeps the target's view of every
    state it visits, labelled with the true fill (the scale on a rig); stage train_fill_dagger trains
    the fill network on those and the demonstrations (``ehil.evaluation.aggregate``). Issue 12: the
    demonstrations show a target above 93 % full only under a thinning stream, the robot's frames
    there show a full one, and the fill network read them low. The stop rule and everything else
    are ehil_fill_stop's."""

    name = "ehil_fill_dagger"
    fill_network = "fill_dagger"
    networks = (*Ehil.networks, "fill_dagger")
    training_stages = (*EhilFillStop.training_stages, "aggregate_fill", "train_fill_dagger")
    views = {"fill_dagger": "target"}


class EhilFillPaced(EhilFillDagger):
    """``ehil_fill_dagger`` whose pouring is paced by the fill reading (``FillPacedController``):
    before the stop, the state is the fill's (s = 1 + floor(fill N)) instead of F2's, and F1 may
    move on to slowing down or leaving only within ``margin`` of the stop. Issue 12: F1 and F2 read
    a target that is not empty at the start as the end of a pour (the demonstrations all start
    empty), so the robot never poured (Table IV's C1, C3), and F1 slowed down early on seen scenes
    (underfills). F3 on F2's f(.), B(.) with the same lambda, M(.) and the stop are ehil_fill_dagger's."""

    name = "ehil_fill_paced"
    controller_class = FillPacedController
    # 5 points of the capacity: over twice the fill networks' mean closed-loop error on the seen
    # scenes at least 80 % full (1.9-2.1 points, breakdowns/diagnose.json fill_reading), chosen
    # before any trial of this method ran.
    controller_settings = {"margin": 0.05}


class EhilFillStall(EhilFillPaced):
    """``ehil_fill_paced`` with the stall stop of ``FillPacedController``: while pouring, a fill
    reading that stopped rising moves the phase to slowing down. Issue 12: in the small bowls the
    fill network reads a brim-full target a few points low, so the fill stop (0.93 read) can come
    after the brim, and the drink runs over while the robot keeps pouring; the level no longer
    rising says so whatever the reading's bias."""

    name = "ehil_fill_stall"
    controller_settings = {
        **EhilFillPaced.controller_settings,
        "stall_frames": 12,  # 0.48 s at 25 Hz: two means of 12 readings each, the reading's frame noise averaged out
        # A quarter of the slowest rise over 12 frames in any training demonstration's pour above half
        # full: 0.042 of the capacity (the 249 training episodes' labels, 20,888 windows; none slower).
        "stall_rise": 0.01,
        "stall_above": 0.5,  # where that rise was measured
        # The reading must first have risen this much in the pour (the stream has arrived): without it,
        # the first exploratory run stopped the pours into a half-full target as they began (Table IV, C1).
        "stall_after": 0.05,
    }


class EhilFillReckon(EhilFillStall):
    """``ehil_fill_stall`` with the reckoned stop of ``FillPacedController``: above 0.9 of the
    capacity the stop goes by the fill reckoned at the rate the fill network read below it.
    Issue 12: near the brim the fill network compresses the level (at 0.95 full and more it reads
    a bowl 3-9 points low in the closed loop), so the fill stop came after the brim in the small
    bowls (scene 21: 13 of 20 overflowed), and the stall stop only once the level stood still."""

    name = "ehil_fill_reckon"
    controller_settings = {
        **EhilFillStall.controller_settings,
        "reckon_frames": 25,  # 1 s at 25 Hz: the rate of the last second the reading is trusted
        # Up to 0.9 the round-1 fill network's reading of the training scenes' rollouts (data/fill_rollouts:
        # 5,896 pouring frames of 80 pours, world seeds no suite uses) keeps its mid-range bias (+0.010 to
        # +0.016 of the capacity from 0 to 0.9); above it the bias falls, -0.009 at 0.9-0.95, -0.086 above 0.95.
        # From 0.3 the stream has arrived (and a target that is not empty at the start is in the band).
        "reckon_band": (0.3, 0.9),
    }


class EhilFillReckonDagger2(EhilFillReckon):
    """``ehil_fill_reckon`` with its fill network after a second round of data aggregation
    (DAgger): stage aggregate_fill2 runs ehil_fill_reckon on the training scenes and keeps the
    target's view of every state it visits, labelled with the true fill; stage train_fill_dagger2
    trains round 1's network on those, round 1's and the demonstrations. DAgger's next round
    (issue 12: rate against rounds): round 1 kept the states ehil_fill_stop visited on train_fill's
    network (57 of its 80 rollouts poured, 15 overflowed); the controller now deployed stops by
    other rules on another network, so it visits other states, near the brim most of all, where the
    network read small bowls low. The rules and their settings are ehil_fill_reckon's."""

    name = "ehil_fill_reckon_dagger2"
    fill_network = "fill_dagger2"
    networks = (*Ehil.networks, "fill_dagger2")
    training_stages = (*EhilFillDagger.training_stages, "aggregate_fill2", "train_fill_dagger2")
    views = {"fill_dagger2": "target"}


class EhilFillLead(EhilFillReckonDagger2):
    """``ehil_fill_reckon_dagger2`` with the lead stop of ``FillPacedController`` and the stall
    stop only near the brim. Issue 12: in Table IV's C7 (an 86-ml bowl, drink added while it
    pours) the bowl filled at about twice the demonstrators' rate at the stop (0.17-0.25 of the
    capacity a second, the demonstrations 0.10-0.14; why, not traced), so the drink still to come
    after a stop at the demonstrators' fill
    ran over the brim (8 of 10); and the stall stop ended pours at half full where the reading,
    not the level, stood still (ice in the target, C6 and C8: 6 underfills). The networks, the
    other rules and their settings are ehil_fill_reckon_dagger2's."""

    name = "ehil_fill_lead"
    controller_settings = {
        **EhilFillReckonDagger2.controller_settings,
        # What arrived after the demonstrators began to slow down over their rate in the second before
        # (the 249 training episodes' labels: median 0.28 s, quartiles 0.24-0.32; their rate then 0.10-0.14
        # of the capacity a second). The robot's own, on round 2's rollouts (data/fill_rollouts2, the 67 of
        # 80 that did not overflow): median 0.27 s.
        "lead_s": 0.28,
        # An overflow needs a brim-full target: both rounds' rollouts of the training scenes (world seeds no
        # suite uses) read a target at least 95 % full no lower than 0.84 (197 pouring frames); 0.75 leaves
        # 9 points for scenes they never showed. Below it a reading that stops rising is the reading's fault.
        "stall_above": 0.75,
    }


class EhilFillLeadDagger3(EhilFillLead):
    """``ehil_fill_lead`` with its fill network after a third round of data aggregation: stage
    aggregate_fill3 runs ehil_fill_lead on the training scenes, a quarter of its pours into an
    empty target and the rest in Table IV's situations (a target not empty at the start, drink or
    ice added while it pours), and stage train_fill_dagger3 trains round 2's network on those,
    the earlier rounds' and the demonstrations. Issue 12: the demonstrations and both earlier
    rounds poured into empty targets, and the fill network read what they never showed wrongly:
    a still target 0.31 full as 0.05 (C3), ice floating in it 4 points off. The rules and their
    settings are ehil_fill_lead's."""

    name = "ehil_fill_lead_dagger3"
    fill_network = "fill_dagger3"
    networks = (*Ehil.networks, "fill_dagger3")
    training_stages = (*EhilFillReckonDagger2.training_stages, "aggregate_fill3", "train_fill_dagger3")
    views = {"fill_dagger3": "target"}


class EhilFillTiltBack(EhilFillLeadDagger3):
    """``ehil_fill_lead_dagger3`` whose slowing down may tilt the cup back below the phase's
    demonstrated tilts (``FillPacedController.free_tilt_back``). Issue 12: M(.) holds theta within
    each phase's range of the demonstrations (widened to the tilt it starts from, so it never
    jumps); every demonstration slowed down with its source cup tilted at least 1.089 rad
    (data/labelled/deploy_stats.json), most of its drink gone. A source fuller than theirs at the
    stop (Table IV's C4: a big cylinder a fifth full at the start) still pours below that tilt,
    and the clamp held it there while the stream ran on (8 of 10 C4 pours; 5 of them overflowed,
    by 2.6 to 19.4 ml). Tilting back only lessens the stream. The networks, the other rules and
    their settings are ehil_fill_lead_dagger3's."""

    name = "ehil_fill_tilt_back"
    controller_settings = {**EhilFillLeadDagger3.controller_settings, "free_tilt_back": True}


class EhilFillStreamTilt(EhilFillTiltBack):
    """``ehil_fill_tilt_back`` whose tilt follows the stream where F3 misreads the pour: slowing
    down begins with the cup tilting back at least as fast as the slowest demonstrator's did, and
    a stream thinner than any demonstration's at a tilt below theirs tilts the cup on (the onset
    and the thin-stream rule of ``FillPacedController``). Issue 12: F3 acts on F2's features,
    which show the target's fill, and the demonstrators' omega at each fill belongs to their
    source's state then. When a fill rule stops the pour, F3 still sees a pouring frame and asks
    to tilt on, and M(.) made that state N's slowest tilt back (-0.021 rad/s): the stream ran on for
    0.4 s (Table IV's C3, a bowl a third full at the start: 7 ml more after a stop at 0.91). Into a
    target half full at the start (C1) F3 asks to tilt back, and M(.) made that the state's slowest
    tilt on: the cup crept from 0.28 to 0.58 rad in 20 s, pouring a tenth of a demonstration's
    rate, until the stall stop ended it at 0.71-0.80 full. The networks, the other rules and their
    settings are ehil_fill_tilt_back's."""

    name = "ehil_fill_stream_tilt"
    controller_settings = {
        **EhilFillTiltBack.controller_settings,
        # The 249 training demonstrations' labels (data/labelled): their mean omega over their first 12 frames
        # (0.48 s) of slowing down, median -0.094 rad/s, the slowest -0.0515 (over 6 frames -0.072, over 25 -0.042).
        "onset_frames": 12,
        "onset_omega": -0.0515,
        # The same demonstrations while pouring with the target 30-90 % full (33,683 frames, the reckoned stop's
        # band): the true fill rose at least 0.040 of the capacity in 12 frames (0.5 % quantile 0.043), with the
        # cup tilted at least 0.787 rad. A slower rise at a lower tilt is a stream none of them poured.
        "thin_frames": 12,
        "thin_rise": 0.040,
        "thin_below": 0.787,
    }


class EhilFillEndsPour(EhilFillStreamTilt):
    """``ehil_fill_stream_tilt`` in which only the fill ends pouring: F1's slowing down and leaving
    are held back while the fill is read below the stop (``margin`` 0 instead of 0.05), so pouring
    ends by the fill, reckoned, lead or stall stop. Issue 12: on 240 trials of the success and
    adaptability suites at world seeds no suite uses (``evaluate.seed`` 90000, the shipped
    variant's networks), 75 of ``ehil_fill_stream_tilt``'s pours ended by F1's slowing down within
    the margin, and 17 of them underfilled, F1 slowing down at a true fill of 0.83-0.88 (the
    demonstrators began to slow down at 0.877 and more: the 249 training episodes' labels). What
    arrived after F1's slowing down (0.023 of the capacity, median) was less than after the fill's
    stops (0.036), whose slowing down begins at the slowest demonstrator's tilt back.
    The margin was the fill network's backup where it read low; the reckoned, lead and stall stops
    read the fill near the brim since. The networks and other rules are ehil_fill_stream_tilt's."""

    name = "ehil_fill_ends_pour"
    controller_settings = {**EhilFillStreamTilt.controller_settings, "margin": 0.0}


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
register(EhilFillStop())
register(EhilFillDagger())
register(EhilFillPaced())
register(EhilFillStall())
register(EhilFillReckon())
register(EhilFillReckonDagger2())
register(EhilFillLead())
register(EhilFillLeadDagger3())
register(EhilFillTiltBack())
register(EhilFillStreamTilt())
register(EhilFillEndsPour())


def networks_of(methods) -> list[str]:
    """The networks the methods run on, each once, in order (a variant shares its base method's)."""
    return list(dict.fromkeys(kind for m in methods for kind in get_method(m).networks))


def view_datasets(cfg, methods) -> dict:
    """View name -> the folder of its ingested frames (``data.<view>_view.out_dir``), for the views
    the methods' networks read."""
    return {v: str(cfg.data[f"{v}_view"].out_dir) for m in methods for v in get_method(m).views.values()}


def get_method(name) -> Method:
    """The registered method of this name (a Method passes through)."""
    if isinstance(name, Method):
        return name
    if name not in METHODS:
        raise ValueError(f"method {name!r}: expected one of {sorted(METHODS)}")
    return METHODS[name]
