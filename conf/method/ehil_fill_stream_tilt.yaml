# Preset: ehil_fill_tilt_back with the thin-stream rule and slowing down's onset; the shipped method less its margin 0.
name: ehil_fill_stream_tilt
algorithm: fill_paced_ehil
fill_network: fill_dagger3
rules:
  reckoned_stop: {frames: 25, band: [0.3, 0.9]}
  lead_stop: {lead_s: 0.28}
  stall_stop: {frames: 12, rise: 0.01, above: 0.75, after: 0.05}
  hold_back_f1: {margin: 0.05}
  state_from_fill: {}
  thin_stream: {frames: 12, rise: 0.040, below: 0.787, band: [0.3, 0.9]}
  fill_stop: {frames: 2}
  slowing_onset: {frames: 12, omega: -0.0515}
  tilt_back: {}
