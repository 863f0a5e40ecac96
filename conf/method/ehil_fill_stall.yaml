# Preset: ehil_fill_paced with the stall stop (a reading that stopped rising above half full).
name: ehil_fill_stall
algorithm: fill_paced_ehil
fill_network: fill_dagger
rules:
  stall_stop: {frames: 12, rise: 0.01, above: 0.5, after: 0.05}
  hold_back_f1: {margin: 0.05}
  state_from_fill: {}
  fill_stop: {frames: 2}
