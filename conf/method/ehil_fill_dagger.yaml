# Preset: ehil_fill_stop with the fill network after one round of data aggregation (stage aggregate_fill).
name: ehil_fill_dagger
algorithm: fill_paced_ehil
fill_network: fill_dagger
rules:
  fill_stop: {frames: 2}
