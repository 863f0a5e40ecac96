# deploy=ablation (`dvc exp run -S deploy=ablation`): the default bundle with every variant of issue 12's
# ablation, each a registered method (ehil.policy.methods) on the same closed-loop trials as the paper's EHIL.
# ehil and bc are the paper's; ehil_target_view is EHIL with F2 on the target's view; ehil_fill_stop is EHIL with
# a stop read from the target's fill; ehil_fill_dagger the same stop with the fill network after a round of data
# aggregation; ehil_fill_paced ehil_fill_dagger with its pouring paced by the fill; ehil_fill_stall
# ehil_fill_paced with a stop when the fill read stops rising; ehil_fill_reckon ehil_fill_stall with a stop by
# the fill reckoned at the rate read below 0.9 of the capacity; ehil_fill_reckon_dagger2 ehil_fill_reckon with
# the fill network after a second round of aggregation, on ehil_fill_reckon's visits; ehil_fill_lead
# ehil_fill_reckon_dagger2 with a stop that counts the drink still to come at the rate read;
# ehil_fill_lead_dagger3 ehil_fill_lead after a third round, on its visits in Table IV's situations too;
# ehil_fill_tilt_back ehil_fill_lead_dagger3 whose slowing down may tilt back below the demonstrated tilts;
# ehil_fill_stream_tilt ehil_fill_tilt_back whose slowing down begins tilting back at least as fast as the
# slowest demonstrator's, and whose cup tilts on while its stream is thinner than any demonstration's;
# ehil_fill_ends_pour ehil_fill_stream_tilt in which F1 cannot end pouring before the fill is read at the stop.
defaults:
  - default
  - _self_

methods: [ehil, bc, ehil_target_view, ehil_fill_stop, ehil_fill_dagger, ehil_fill_paced, ehil_fill_stall,
  ehil_fill_reckon, ehil_fill_reckon_dagger2, ehil_fill_lead, ehil_fill_lead_dagger3, ehil_fill_tilt_back,
  ehil_fill_stream_tilt, ehil_fill_ends_pour]
