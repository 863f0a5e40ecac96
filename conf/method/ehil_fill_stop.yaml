# Preset: the paper's EHIL with one rule, a stop read from the fill (train_fill's network), ehil_fill_ends_pour's ancestor.
name: ehil_fill_stop
algorithm: fill_paced_ehil
fill_network: fill
rules:
  fill_stop: {frames: 2}
