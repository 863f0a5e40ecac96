# Online deployment (paper Section II-D): lambda for B(.), the safety constraints, the bundle.
alpha_quantile: 0.99  # acceleration limit = this quantile of the demonstrations' |d omega/dt|; null: M(.) alone
tune:  # stage tune_lambda: replay demonstrations not trained on through F1/F2 with B(.); writes models/lambda.json
  grid: [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45]  # a fixed lambda: a grid of one, e.g. [0.2] (the paper's)
  splits: [test, heldout]
  trace_episodes: 2  # Fig. 8: state traces per lambda of this many episodes
bundle_dir: bundle
# The methods the bundle ships; evaluate_online runs each of them on the same trials (what is evaluated is
# what is shipped): the paper's EHIL and BC, and ehil_fill_tilt_on, the variant that pours best in the world
# with the fewest rules (issues 12 and 38: EHIL with a stop and a pace read from the target's fill, after four
# rounds of data aggregation; its pouring ends by the fill alone, not by F1).
# The ablation of every preset is the laboratory's stage ablation (research/dvc.yaml, evaluate.ablation).
methods: [ehil, bc, ehil_fill_tilt_on]
registered_model: ehil-pouring  # MLflow model registry name
