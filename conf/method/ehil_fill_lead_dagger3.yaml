# Preset: ehil_fill_lead on the fill network after three rounds of data aggregation.
name: ehil_fill_lead_dagger3
algorithm: fill_paced_ehil
fill_network: fill_dagger3
rules:
  reckoned_stop: {frames: 25, band: [0.3, 0.9]}
  lead_stop: {lead_s: 0.28}
  stall_stop: {frames: 12, rise: 0.01, above: 0.75, after: 0.05}
  hold_back_f1: {margin: 0.05}
  state_from_fill: {}
  fill_stop: {frames: 2}
