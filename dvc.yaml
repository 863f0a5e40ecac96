# The product: `dvc repro` runs what a user needs, from recordings to an explained, signed bundle
# (`dvc dag` draws it). What exists to decide the design (the diagnosis ladder, the world's
# failure modes) is the laboratory's pipeline, research/dvc.yaml (docs/laboratory.md).
# Each stage is one script in pipelines/ wiring params.yaml to library calls. Its deps are the
# code that script can import (tests/test_architecture.py checks it) and the data it reads;
# its params are the keys it reads.
stages:
  episodes:
    cmd: python pipelines/episodes.py
    deps:
      - pipelines/episodes.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/sim/__init__.py
      - src/ehil/sim/geometry.py
      - src/ehil/sim/record.py
      - src/ehil/sim/render.py
      - src/ehil/sim/scenes.py
      - src/ehil/sim/teleop.py
      - src/ehil/sim/world.py
    params:
      - seed
      - world
      - data.episodes
    outs:
      - ${data.episodes.out_dir}
      - metrics/episodes.json:
          cache: false

  ingest:
    cmd: python pipelines/ingest.py
    deps:
      - pipelines/ingest.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - ${data.ingest.input_dir}
    params:
      - data.ingest
    outs:
      - ${data.ingest.out_dir}
      - metrics/ingest.json:
          cache: false

  ingest_target_view:  # the same episodes as F2's view of the target sees them (method ehil_target_view)
    cmd: python pipelines/ingest.py target_view
    deps:
      - pipelines/ingest.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - ${data.ingest.input_dir}
    params:
      - data.ingest
      - data.target_view
    outs:
      - ${data.target_view.out_dir}
      - metrics/ingest_target_view.json:
          cache: false

  label:
    cmd: python pipelines/label.py
    deps:
      - pipelines/label.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/inspect.py
      - src/ehil/data/label.py
      - ${data.ingest.out_dir}
    params:
      - seed
      - data.label
    outs:
      - breakdowns/label.json:  # the whole document; metrics/label.json holds its headline
          cache: false
      - ${data.label.out_dir}
      - plots/label_timelines.png
      - metrics/label.json:
          cache: false
    plots:
      - plots/phase_counts.csv:
          template: count_by_split  # .dvc/plots/: a bar per split, side by side
          x: frames
          y: phase
      - plots/state_counts.csv:
          template: count_by_split
          x: frames
          y: state

  train_phase:
    cmd: python pipelines/train_phase.py
    deps: &train_deps
      - pipelines/train_phase.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/label.py
      - src/ehil/models
      - src/ehil/training
      - ${data.ingest.out_dir}
      - ${data.label.out_dir}
    params: &train_params
      - seed
      - model
      - train
      - trainer
      - data.ingest.fps  # BC's horizon in frames
      - data.label.n_states
    outs:
      - ${train.out_dir}/phase
      - metrics/train_phase.json:
          cache: false

  train_state:
    cmd: python pipelines/train_state.py
    deps:
      - pipelines/train_state.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/label.py
      - src/ehil/models
      - src/ehil/training
      - ${data.ingest.out_dir}
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
    params: *train_params
    outs:
      - ${train.out_dir}/state
      - metrics/train_state.json:
          cache: false

  train_state_target:
    cmd: python pipelines/train_state_target.py
    deps:
      - pipelines/train_state_target.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/label.py
      - src/ehil/models
      - src/ehil/training
      - ${data.ingest.out_dir}/index.parquet  # the view's frames must be these, in this order
      - ${data.target_view.out_dir}
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
    params:
      - seed
      - model
      - train
      - trainer
      - data.ingest.fps
      - data.label.n_states
      - data.target_view
    outs:
      - ${train.out_dir}/state_target
      - metrics/train_state_target.json:
          cache: false

  train_fill:  # the target's fill from its view, for the method ehil_fill_stop
    cmd: python pipelines/train_fill.py
    deps:
      - pipelines/train_fill.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/label.py
      - src/ehil/models
      - src/ehil/training
      - ${data.ingest.out_dir}/index.parquet  # the view's frames must be these, in this order
      - ${data.target_view.out_dir}
      - ${data.label.out_dir}
      - ${train.out_dir}/state_target
    params:
      - seed
      - model
      - train
      - trainer
      - data.ingest.fps
      - data.label.n_states
      - data.target_view
    outs:
      - ${train.out_dir}/fill
      - metrics/train_fill.json:
          cache: false

  train_action:
    cmd: python pipelines/train_action.py
    deps:
      - pipelines/train_action.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/label.py
      - src/ehil/models
      - src/ehil/training
      - ${data.ingest.out_dir}
      - ${data.label.out_dir}
      - ${train.out_dir}/state
    params: *train_params
    outs:
      - ${train.out_dir}/action
      - metrics/train_action.json:
          cache: false

  train_bc:
    cmd: python pipelines/train_bc.py
    deps:
      - pipelines/train_bc.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/label.py
      - src/ehil/models
      - src/ehil/training
      - ${data.ingest.out_dir}
      - ${data.label.out_dir}
    params: *train_params
    outs:
      - ${train.out_dir}/bc
      - metrics/train_bc.json:
          cache: false

  evaluate_offline:
    cmd: python pipelines/evaluate_offline.py
    deps:
      - pipelines/evaluate_offline.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/label.py
      - src/ehil/models
      - src/ehil/policy
      - src/ehil/evaluation/__init__.py
      - src/ehil/evaluation/offline.py
      - conf/method  # every preset: each fill network it names is evaluated
      - ${data.ingest.out_dir}
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
      - ${train.out_dir}/action
      - ${train.out_dir}/bc
      - ${train.out_dir}/state_target
      - ${train.out_dir}/fill
      - ${train.out_dir}/fill_dagger
      - ${train.out_dir}/fill_dagger2
      - ${train.out_dir}/fill_dagger3
      - ${train.out_dir}/fill_dagger4
      - ${train.out_dir}/fill_dagger5
      - ${data.target_view.out_dir}
    params:
      - train.frame_stride  # train accuracy is over the frames trained on
      - data.target_view.out_dir
    outs:
      - breakdowns/offline.json:  # the whole document; metrics/offline.json holds its headline
          cache: false
      - plots/offline_predictions.parquet
      - plots/confusion_phase.png
      - plots/confusion_state.png
      - plots/confusion_state_target.png
      - metrics/offline.json:
          cache: false
    plots:
      - plots/confusion_phase.csv:
          template: confusion
          x: predicted
          y: actual
      - plots/confusion_state.csv:
          template: confusion
          x: predicted
          y: actual
      - plots/confusion_state_target.csv:
          template: confusion
          x: predicted
          y: actual
      - plots/offline_per_scene.csv:
          template: bar_horizontal  # a bar per scene (scenes are categories, not a line)
          x: state_accuracy
          y: scene

  tune_lambda:
    cmd: python pipelines/tune_lambda.py
    deps:
      - pipelines/tune_lambda.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/label.py
      - src/ehil/models
      - src/ehil/policy
      - src/ehil/evaluation/__init__.py
      - src/ehil/evaluation/lambda_tuning.py
      - ${data.ingest.out_dir}
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
    params:
      - deploy.alpha_quantile
      - deploy.tune
    outs:
      - breakdowns/tune_lambda.json:  # the whole document; metrics/tune_lambda.json holds its headline
          cache: false
      - ${train.out_dir}/lambda.json  # the lambda of B(.) for these networks: evaluate_online, export and sweeps read it
      - plots/lambda_traces.png
      - metrics/tune_lambda.json:
          cache: false
    plots:
      - plots/lambda_grid.csv:
          x: lambda
          y: accuracy







  # The rounds of data aggregation (DAgger) for the fill network, written once. A round rolls out its
  # preset (train.<network>.rollouts.method) on the network before it, keeps the target's view of every
  # state it visits labelled by the true fill, and trains that network on every round's frames and the
  # demonstrations. An item names what the config cannot be interpolated into here: the network the
  # round trains, the one it pours on, its preset and its rollouts' folder (tests/test_config.py checks
  # them against train.<network>). A round's training reads every earlier round's rollouts too; they
  # reach it through the network before it, which was trained on them.
  aggregate_fill:
    foreach:
      '1': {stage: aggregate_fill, network: fill_dagger, init: fill, preset: ehil_fill_stop, rollouts: data/fill_rollouts}
      '2': {stage: aggregate_fill2, network: fill_dagger2, init: fill_dagger, preset: ehil_fill_reckon, rollouts: data/fill_rollouts2}
      '3': {stage: aggregate_fill3, network: fill_dagger3, init: fill_dagger2, preset: ehil_fill_lead, rollouts: data/fill_rollouts3}
      '4': {stage: aggregate_fill4, network: fill_dagger4, init: fill_dagger3, preset: ehil_fill_ends_pour_dagger3, rollouts: data/fill_rollouts4}
      '5': {stage: aggregate_fill5, network: fill_dagger5, init: fill_dagger4, preset: ehil_fill_tilt_on_dagger4, rollouts: data/fill_rollouts5}
    do:
      cmd: python pipelines/aggregate_fill.py ${item.stage}
      deps:
        - pipelines/aggregate_fill.py
        - src/ehil/__init__.py
        - src/ehil/cpu_dispatch.py
        - src/ehil/parallel.py
        - src/ehil/quiet.py
        - src/ehil/config.py
        - src/ehil/tracking.py
        - src/ehil/vocabulary
        - src/ehil/plotting.py
        - src/ehil/data/__init__.py
        - src/ehil/data/ingest.py
        - src/ehil/data/label.py
        - src/ehil/models
        - src/ehil/policy
        - src/ehil/deploy/__init__.py
        - src/ehil/deploy/bundle.py
        - src/ehil/deploy/export.py
        - src/ehil/deploy/runtime.py
        - src/ehil/rollout
        - src/ehil/sim/__init__.py
        - src/ehil/sim/geometry.py
        - src/ehil/sim/record.py
        - src/ehil/sim/render.py
        - src/ehil/sim/scenes.py
        - src/ehil/sim/teleop.py
        - src/ehil/sim/world.py
        - src/ehil/evaluation/__init__.py
        - src/ehil/evaluation/aggregate.py
        - src/ehil/evaluation/online.py
        - src/ehil/evaluation/lambda_tuning.py
        - conf/method/${item.preset}.yaml  # the preset this round rolls out (train.<network>.rollouts.method)
        - ${data.label.out_dir}
        - ${train.out_dir}/phase
        - ${train.out_dir}/state
        - ${train.out_dir}/action
        - ${train.out_dir}/${item.init}
        - ${train.out_dir}/lambda.json
      params:
        - seed
        - world
        - deploy.alpha_quantile
        - evaluate.workers
        - data.ingest.resolution
        - data.ingest.fps
        - train.fill.top_fill
        - train.${item.network}.earlier_rollouts  # the round's number (its rollouts' names)
        - train.${item.network}.rollouts
        - evaluate.rule_ablation.scenes  # the design trials' scenes, which no round pours
      outs:
        - ${item.rollouts}
        - metrics/${item.stage}.json:
            cache: false

  train_fill_dagger:
    foreach:
      '1': {network: fill_dagger, init: fill, rollouts: data/fill_rollouts}
      '2': {network: fill_dagger2, init: fill_dagger, rollouts: data/fill_rollouts2}
      '3': {network: fill_dagger3, init: fill_dagger2, rollouts: data/fill_rollouts3}
      '4': {network: fill_dagger4, init: fill_dagger3, rollouts: data/fill_rollouts4}
      '5': {network: fill_dagger5, init: fill_dagger4, rollouts: data/fill_rollouts5}
    do:
      cmd: python pipelines/train_fill_dagger.py ${item.network}
      deps:
        - pipelines/train_fill_dagger.py
        - src/ehil/__init__.py
        - src/ehil/cpu_dispatch.py
        - src/ehil/parallel.py
        - src/ehil/quiet.py
        - src/ehil/config.py
        - src/ehil/tracking.py
        - src/ehil/vocabulary
        - src/ehil/plotting.py
        - src/ehil/data/__init__.py
        - src/ehil/data/ingest.py
        - src/ehil/data/label.py
        - src/ehil/models
        - src/ehil/training
        - ${data.ingest.out_dir}/index.parquet  # the view's frames must be these, in this order
        - ${data.target_view.out_dir}
        - ${data.label.out_dir}
        - ${train.out_dir}/${item.init}
        - ${item.rollouts}
      params:
        - seed
        - model
        - train
        - trainer
        - data.ingest.fps
        - data.label.n_states
        - data.target_view
      outs:
        - ${train.out_dir}/${item.network}
        - metrics/train_${item.network}.json:
            cache: false

  evaluate_online:
    cmd: python pipelines/evaluate_online.py
    deps:
      - pipelines/evaluate_online.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/label.py
      - src/ehil/models
      - src/ehil/policy
      - src/ehil/deploy/__init__.py
      - src/ehil/deploy/bundle.py
      - src/ehil/deploy/export.py
      - src/ehil/deploy/runtime.py
      - src/ehil/rollout
      - src/ehil/sim/__init__.py
      - src/ehil/sim/geometry.py
      - src/ehil/sim/record.py
      - src/ehil/sim/render.py
      - src/ehil/sim/scenes.py
      - src/ehil/sim/teleop.py
      - src/ehil/sim/world.py
      - src/ehil/evaluation/__init__.py
      - src/ehil/evaluation/online.py
      - src/ehil/evaluation/lambda_tuning.py
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
      - ${train.out_dir}/action
      - ${train.out_dir}/bc
      - ${train.out_dir}/state_target
      - ${train.out_dir}/fill
      - ${train.out_dir}/fill_dagger
      - ${train.out_dir}/fill_dagger2
      - ${train.out_dir}/fill_dagger3
      - ${train.out_dir}/fill_dagger4
      - ${train.out_dir}/fill_dagger5
      - ${train.out_dir}/lambda.json
    params:
      - method  # the shipped method's rules (conf/method/ehil_fill_tilt_on.yaml, as composed)
      - world
      - deploy.alpha_quantile
      - deploy.methods
      - evaluate
      - data.ingest.resolution
      - data.ingest.fps
      - data.label.n_states
    outs:
      - breakdowns/online.json:  # the whole document; metrics/online.json holds its headline
          cache: false
      - ${evaluate.out_dir}
      - plots/online_success.png
    metrics:
      - metrics/online.json:
          cache: false
    plots:
      - plots/online_success.csv:
          template: success_by_method  # .dvc/plots/: a bar per method and case, a row per suite, 95 % intervals
          x: rate
          y: case

  export:
    cmd: python pipelines/export.py
    deps:
      - pipelines/export.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/label.py
      - src/ehil/models
      - src/ehil/policy
      - src/ehil/deploy
      - src/ehil/evaluation/__init__.py
      - src/ehil/evaluation/lambda_tuning.py
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
      - ${train.out_dir}/action
      - ${train.out_dir}/bc
      - ${train.out_dir}/state_target
      - ${train.out_dir}/fill
      - ${train.out_dir}/fill_dagger
      - ${train.out_dir}/fill_dagger2
      - ${train.out_dir}/fill_dagger3
      - ${train.out_dir}/fill_dagger4
      - ${train.out_dir}/fill_dagger5
      - ${train.out_dir}/lambda.json
      - breakdowns/tune_lambda.json
      - breakdowns/offline.json
      - breakdowns/online.json
    params:
      - method  # the shipped method's rules (conf/method/ehil_fill_tilt_on.yaml, as composed)
      - profile
      - deploy.alpha_quantile
      - deploy.methods
      - deploy.bundle_dir
      - deploy.registered_model
      - data.ingest.resolution
      - data.ingest.fps
    outs:
      - breakdowns/export.json:  # the whole document; metrics/export.json holds its headline
          cache: false
      - ${deploy.bundle_dir}
      - metrics/export.json:
          cache: false

  explain:
    cmd: python pipelines/explain.py
    deps:
      - pipelines/explain.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data/__init__.py
      - src/ehil/data/ingest.py
      - src/ehil/data/label.py
      - src/ehil/models
      - src/ehil/policy
      - src/ehil/deploy/__init__.py
      - src/ehil/deploy/bundle.py
      - src/ehil/deploy/export.py
      - src/ehil/deploy/runtime.py
      - src/ehil/rollout
      - src/ehil/sim/__init__.py
      - src/ehil/sim/geometry.py
      - src/ehil/sim/record.py
      - src/ehil/sim/render.py
      - src/ehil/sim/scenes.py
      - src/ehil/sim/teleop.py
      - src/ehil/sim/world.py
      - src/ehil/evaluation/__init__.py
      - src/ehil/evaluation/online.py  # the pours run as evaluate_online runs them
      - src/ehil/evaluation/lambda_tuning.py
      - src/ehil/explain
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
      - ${deploy.bundle_dir}
      - ${evaluate.out_dir}
      - plots/offline_predictions.parquet  # criterion 4's tolerance: F2 on the demonstrations held out
    params:
      - method  # the shipped method's rules (conf/method/ehil_fill_tilt_on.yaml, as composed)
      - seed
      - explain
      - evaluate.workers  # the pours run on as many processes
      - world
      - data.ingest.resolution
      - data.label.n_states
    outs:
      - breakdowns/explain.json:  # the whole document; metrics/explain.json holds its headline
          cache: false
      - ${explain.out_dir}
      - metrics/explain.json:
          cache: false

# The figures that are pictures (PNG outputs of the stages above), so `dvc plots show` puts them
# on the page beside the data plots (.dvc/plots.html: the page, with Vega inlined, so it draws offline).
plots:
  - plots/label_timelines.png
  - plots/confusion_phase.png
  - plots/confusion_state.png
  - plots/confusion_state_target.png
  - plots/lambda_traces.png
  - plots/online_success.png
