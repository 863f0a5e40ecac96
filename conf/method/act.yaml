# The ACT-style baseline (issue 36; Zhao et al. 2023, LeRobot's act): a ResNet trunk's feature map,
# a transformer encoder-decoder, the tilts of the next laboratory.act.network.chunk steps; temporal
# ensembling at run time (laboratory.act.ensemble_m). Trained by the laboratory's stage train_act
# (ehil.policy.methods.Act), not by the default `dvc repro`.
name: act
