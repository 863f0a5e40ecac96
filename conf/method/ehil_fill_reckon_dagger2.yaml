# ehil_fill_reckon with the fill network after a second round of data aggregation (ehil.policy.methods.
# EhilFillReckonDagger2, issue 12): stage aggregate_fill2 keeps the states ehil_fill_reckon visits on the training
# scenes, labelled with the true fill; stage train_fill_dagger2 trains round 1's network on both rounds' frames and
# the demonstrations. The rules and their settings are ehil_fill_reckon's.
name: ehil_fill_reckon_dagger2
