# EHIL with a stop read from the fill, the fill network after one round of data aggregation
# (ehil.policy.methods.EhilFillDagger, issue 12): stage aggregate_fill runs ehil_fill_stop on the training
# scenes and keeps the target's view of the states it visits with their true fill (a scale on a rig);
# stage train_fill_dagger trains train_fill's network on them and the demonstrations. The stop rule,
# F1, F2, F3 on f(.), B(.), M(.) and the rest of Algorithm 2 are ehil_fill_stop's.
name: ehil_fill_dagger
