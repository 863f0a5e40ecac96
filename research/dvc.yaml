# The laboratory: what exists to decide the design, beside the product (docs/laboratory.md).
# `dvc repro research/dvc.yaml` runs it; it reads the product pipeline's outputs (dvc.yaml at the
# root) and writes its own. Its stages run from the project root (wdir) with the root's params.yaml.
vars:
  - ../params.yaml
stages:
  world_failure_modes:
    wdir: ..
    cmd: python pipelines/world_failure_modes.py
    deps:
      - pipelines/world_failure_modes.py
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
      - src/ehil/sim/failure_modes.py
    params:
      - seed
      - world
    outs:
      - breakdowns/world_failure_modes.json:  # the whole document; metrics/world_failure_modes.json holds its headline
          cache: false
      - plots/world_failure_modes.png
      - metrics/world_failure_modes.json:
          cache: false

  diagnose:
    wdir: ..
    cmd: python pipelines/diagnose.py
    deps:
      - pipelines/diagnose.py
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
      - src/ehil/evaluation/diagnose.py
      - ${data.ingest.out_dir}
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
      - ${train.out_dir}/action
      - ${train.out_dir}/lambda.json
      - ${evaluate.out_dir}
      - plots/offline_predictions.parquet
    params:
      - seed
      - world
      - deploy.alpha_quantile
      - evaluate  # the success suite's trials are planned by plan_trials, which reads every suite
      - data.episodes.operators
      - data.ingest.resolution
      - data.ingest.fps
      - data.label.n_states
    outs:
      - breakdowns/diagnose.json:  # the whole document; metrics/diagnose.json holds its headline
          cache: false
      - ${evaluate.diagnose.out_dir}
      - plots/diagnose_ladder.png
      - metrics/diagnose.json:
          cache: false
    plots:
      - plots/diagnose_ladder.csv:
          template: rate_by_case  # .dvc/plots/: a bar per rung and suite (seen, unseen, overall), 95 % intervals
          x: rate
          y: rung

  ablation:  # every preset and the paper's methods on the product's trials, and EHIL against lambda
    wdir: ..
    cmd: python pipelines/evaluate_online.py ablation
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
      - conf/method  # every preset (evaluate.ablation.methods: null)
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
      - ${train.out_dir}/action
      - ${train.out_dir}/bc
      - ${train.out_dir}/act  # the ACT-style baseline (stage train_act)
      - ${train.out_dir}/bc_long_horizon  # BC's honest best (stage train_bc_long_horizon)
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
      - evaluate
      - data.ingest.resolution
      - data.ingest.fps
      - data.label.n_states
    outs:
      - breakdowns/ablation.json:  # the whole document; metrics/ablation.json holds its headline
          cache: false
      - ${evaluate.ablation.out_dir}
      - plots/ablation_success.png
      - metrics/ablation.json:
          cache: false
    plots:
      - plots/ablation_success.csv:
          template: success_by_method  # .dvc/plots/: a bar per method and case, a row per suite, 95 % intervals
          x: rate
          y: case

  rule_ablation:  # the shipped method with each rule left out, on the design draw, beside the paper's EHIL
    wdir: ..
    cmd: python pipelines/rule_ablation.py
    deps:
      - pipelines/rule_ablation.py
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
      - src/ehil/evaluation/rule_ablation.py
      - conf/method  # the preset evaluate.rule_ablation.method names
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
      - ${train.out_dir}/action
      - ${train.out_dir}/fill_dagger5  # the shipped preset's fill network
      - ${train.out_dir}/lambda.json
    params:
      - method  # the shipped method's rules (conf/method/ehil_fill_tilt_on.yaml, as composed)
      - world
      - deploy.alpha_quantile
      - evaluate
      - data.ingest.resolution
      - data.ingest.fps
      - data.label.n_states
    outs:
      - breakdowns/rule_ablation.json:  # the whole document; metrics/rule_ablation.json holds its headline
          cache: false
      - ${evaluate.rule_ablation.out_dir}
      - plots/rule_ablation.png
      - plots/rule_ablation.csv  # the table: a row per variant, its rate, interval, cost and verdict
      - metrics/rule_ablation.json:
          cache: false

  design_screen:  # candidates on both design draws (the wide one and the one within Tables I and II), paired with the shipped method
    wdir: ..
    cmd: python pipelines/design_screen.py
    deps:
      - pipelines/design_screen.py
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
      - src/ehil/evaluation/rule_ablation.py
      - src/ehil/evaluation/design_screen.py
      - conf/method  # the shipped preset and the candidates' (laboratory.design_screen)
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
      - ${train.out_dir}/action
      - ${train.out_dir}/fill_dagger4  # the candidates' fill network
      - ${train.out_dir}/fill_dagger5  # the shipped preset's
      - ${train.out_dir}/lambda.json
    params:
      - method
      - world
      - deploy.alpha_quantile
      - evaluate
      - laboratory.design_screen
      - data.ingest.resolution
      - data.ingest.fps
      - data.label.n_states
    outs:
      - breakdowns/design_screen.json:  # the whole document; metrics/design_screen.json holds its headline
          cache: false
      - ${laboratory.design_screen.out_dir}
      - plots/design_screen.png
      - plots/design_screen.csv  # the table: a row per draw and method, its rate, interval, gain and verdict
      - metrics/design_screen.json:
          cache: false

  hierarchy_dagger:  # the paper's remedy: DAgger of the robot's own frames for F1/F2, the paper's EHIL with no rule
    wdir: ..
    cmd: python pipelines/hierarchy_dagger.py
    deps:
      - pipelines/hierarchy_dagger.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data
      - src/ehil/models
      - src/ehil/training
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
      - src/ehil/evaluation/aggregate.py
      - src/ehil/evaluation/rule_ablation.py
      - src/ehil/evaluation/hierarchy_dagger.py
      - ${data.ingest.out_dir}
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
      - ${train.out_dir}/action
      - ${train.out_dir}/lambda.json
      - ${evaluate.out_dir}  # the paper's EHIL and the shipped method on the report draw and the success suite
      - ${evaluate.rule_ablation.out_dir}  # and on the design draw
    params:
      - method  # the shipped method, beside which it is reported
      - seed
      - model
      - train
      - trainer
      - world
      - deploy.alpha_quantile
      - evaluate
      - laboratory.hierarchy_dagger
      - data.ingest
      - data.label
    outs:
      - breakdowns/hierarchy_dagger.json:  # the whole document; metrics/hierarchy_dagger.json holds its headline
          cache: false
      - ${laboratory.hierarchy_dagger.out_dir}
      - plots/hierarchy_dagger.png
      - plots/hierarchy_dagger.csv  # the table: per suite, each method's rate and interval
      - metrics/hierarchy_dagger.json:
          cache: false

  drawn_fill_round:  # one more round of the fill network's aggregation, on drawn design scenes (issue 38)
    wdir: ..
    cmd: python pipelines/drawn_fill_round.py
    deps:
      - pipelines/drawn_fill_round.py
      - src/ehil/__init__.py
      - src/ehil/cpu_dispatch.py
      - src/ehil/parallel.py
      - src/ehil/quiet.py
      - src/ehil/config.py
      - src/ehil/tracking.py
      - src/ehil/vocabulary
      - src/ehil/plotting.py
      - src/ehil/data
      - src/ehil/models
      - src/ehil/training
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
      - src/ehil/evaluation/aggregate.py
      - src/ehil/evaluation/rule_ablation.py
      - src/ehil/evaluation/hierarchy_dagger.py
      - src/ehil/evaluation/drawn_round.py
      - ${data.ingest.out_dir}
      - ${data.target_view.out_dir}
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
      - ${train.out_dir}/action
      - ${train.out_dir}/lambda.json
      - ${train.out_dir}/${laboratory.drawn_fill_round.network}
      - ${train.fill_dagger.rollouts.out_dir}  # every earlier round's frames stay in the set
      - ${train.fill_dagger2.rollouts.out_dir}
      - ${train.fill_dagger3.rollouts.out_dir}
      - ${train.fill_dagger4.rollouts.out_dir}
      - ${train.fill_dagger5.rollouts.out_dir}
    params:
      - method  # the shipped method: its pours are the round's, and it runs with both networks
      - seed
      - model
      - train
      - trainer
      - world
      - deploy.alpha_quantile
      - evaluate
      - laboratory.drawn_fill_round
      - data.ingest
      - data.label
      - data.target_view
    outs:
      - breakdowns/drawn_fill_round.json:  # the whole document; metrics/drawn_fill_round.json holds its headline
          cache: false
      - ${laboratory.drawn_fill_round.out_dir}
      - plots/drawn_fill_round.png
      - plots/drawn_fill_round.csv  # the table: per suite, the network before and after, rate and interval
      - metrics/drawn_fill_round.json:
          cache: false

  train_act:  # the ACT-style baseline (issue 36): the policy a user would pick instead of the paper's BC
    wdir: ..
    cmd: python pipelines/train_act.py
    deps:
      - pipelines/train_act.py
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
    params:
      - seed
      - model  # its trunk (its transformer and chunk: laboratory.act.network)
      - train  # its frames, augmentation and optimiser, as BC's
      - trainer
      - laboratory.act
      - data.label.n_states
    outs:
      - ${train.out_dir}/act
      - metrics/train_act.json:
          cache: false

  train_bc_long_horizon:  # the paper's BC on the tilt further ahead (issue 36): its honest best
    wdir: ..
    cmd: python pipelines/train_bc_long_horizon.py
    deps:
      - pipelines/train_bc_long_horizon.py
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
    params:
      - seed
      - model
      - train  # the paper's BC's frames, augmentation, optimiser and epochs
      - trainer
      - laboratory.bc_long_horizon
      - data.ingest.fps  # its horizon in frames
      - data.label.n_states
    outs:
      - ${train.out_dir}/bc_long_horizon
      - metrics/train_bc_long_horizon.json:
          cache: false

  baselines:  # the baselines a reviewer asks for (issue 36): the paper's EHIL and BC, the ACT-style policy, same trials
    wdir: ..
    cmd: python pipelines/baselines.py
    deps:
      - pipelines/baselines.py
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
      - src/ehil/evaluation/rule_ablation.py
      - src/ehil/evaluation/baselines.py
      - ${data.label.out_dir}
      - ${train.out_dir}/phase
      - ${train.out_dir}/state
      - ${train.out_dir}/action
      - ${train.out_dir}/bc
      - ${train.out_dir}/act
      - ${train.out_dir}/bc_long_horizon
      - ${train.out_dir}/lambda.json
      - conf/method/bc_long_horizon.yaml
    params:
      - world
      - deploy.alpha_quantile
      - evaluate  # the product's suites, their trials and seeds
      - laboratory.baselines
      - data.ingest.resolution
      - data.ingest.fps
      - data.label.n_states
    outs:
      - breakdowns/baselines.json:  # the whole document; metrics/baselines.json holds its headline
          cache: false
      - ${laboratory.baselines.out_dir}
      - plots/baselines_success.png
      - metrics/baselines.json:
          cache: false
    plots:
      - plots/baselines_success.csv:
          template: success_by_method
          x: rate
          y: case

  bc_oracle_fill:  # BC's oracle rung (issue 36): the paper's BC fed the target's true fill in a gauge; a diagnosis
    wdir: ..
    cmd: python pipelines/bc_oracle_fill.py
    deps:
      - pipelines/bc_oracle_fill.py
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
      - src/ehil/evaluation/rule_ablation.py
      - src/ehil/evaluation/baselines.py
      - src/ehil/evaluation/bc_oracle.py
      - ${data.ingest.out_dir}
      - ${data.label.out_dir}
      - ${laboratory.baselines.out_dir}  # the paper's BC and BC at its best on the same trials
    params:
      - seed
      - model
      - train  # the paper's BC's frames, augmentation, optimiser and epochs
      - trainer
      - world
      - deploy.alpha_quantile
      - evaluate  # the success suite's trials and seeds
      - laboratory.bc_oracle_fill
      - data.ingest.resolution
      - data.ingest.fps
      - data.label.n_states
    outs:
      - breakdowns/bc_oracle_fill.json:  # the whole document; metrics/bc_oracle_fill.json holds its headline
          cache: false
      - ${laboratory.bc_oracle_fill.out_dir}
      - metrics/bc_oracle_fill.json:
          cache: false

plots:
  - ../plots/world_failure_modes.png
  - ../plots/diagnose_ladder.png
  - ../plots/ablation_success.png
  - ../plots/rule_ablation.png
  - ../plots/design_screen.png
  - ../plots/hierarchy_dagger.png
  - ../plots/baselines_success.png
