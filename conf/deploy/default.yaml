# Online deployment (paper Section II-D): lambda for B(.), the safety constraints, the bundle.
alpha_quantile: 0.99  # acceleration limit = this quantile of the demonstrations' |d omega/dt|; null: M(.) alone
tune:  # stage tune_lambda: replay demonstrations not trained on through F1/F2 with B(.); writes models/lambda.json
  grid: [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45]  # a fixed lambda: a grid of one, e.g. [0.2] (the paper's)
  splits: [test, heldout]
  trace_episodes: 2  # Fig. 8: state traces per lambda of this many episodes
bundle_dir: bundle
# The methods the bundle ships; evaluate_online runs each of them on the same trials (what is evaluated is
# what is shipped). ehil and bc are the paper's; ehil_target_view is EHIL with F2 on the target's view;
# ehil_fill_stop is EHIL with a stop read from the target's fill; ehil_fill_dagger the same stop with the fill
# network after a round of data aggregation; ehil_fill_paced ehil_fill_dagger with its pouring paced by the fill;
# ehil_fill_stall ehil_fill_paced with a stop when the fill read stops rising; ehil_fill_reckon ehil_fill_stall
# with a stop by the fill reckoned at the rate read below 0.9 of the capacity; ehil_fill_reckon_dagger2
# ehil_fill_reckon with the fill network after a second round of aggregation, on ehil_fill_reckon's visits;
# ehil_fill_lead ehil_fill_reckon_dagger2 with a stop that counts the drink still to come at the rate read;
# ehil_fill_lead_dagger3 ehil_fill_lead after a third round, on its visits in Table IV's situations too;
# ehil_fill_tilt_back ehil_fill_lead_dagger3 whose slowing down may tilt back below the demonstrated tilts;
# ehil_fill_stream_tilt ehil_fill_tilt_back whose slowing down begins tilting back at least as fast as the
# slowest demonstrator's, and whose cup tilts on while its stream is thinner than any demonstration's;
# ehil_fill_stream_tilt_dagger4 ehil_fill_stream_tilt after a fourth round, on its visits.
methods: [ehil, bc, ehil_target_view, ehil_fill_stop, ehil_fill_dagger, ehil_fill_paced, ehil_fill_stall,
  ehil_fill_reckon, ehil_fill_reckon_dagger2, ehil_fill_lead, ehil_fill_lead_dagger3, ehil_fill_tilt_back,
  ehil_fill_stream_tilt, ehil_fill_stream_tilt_dagger4]
registered_model: ehil-pouring  # MLflow model registry name
