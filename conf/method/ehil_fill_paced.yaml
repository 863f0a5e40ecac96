# Preset: ehil_fill_dagger paced by the fill: the state read from it, and F1 held back until 5 points below the stop.
name: ehil_fill_paced
algorithm: fill_paced_ehil
fill_network: fill_dagger
rules:
  hold_back_f1: {margin: 0.05}
  state_from_fill: {}
  fill_stop: {frames: 2}
