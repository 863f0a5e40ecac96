# The default pipeline: `dvc repro`. `dvc dag` draws it.
# Each stage is one script in pipelines/ reading its block of params.yaml.
stages:
  episodes:
    cmd: python pipelines/episodes.py
    deps:
      - pipelines/episodes.py
      - src/ehil/sim
      - src/ehil/data/episode_format.py
    params:
      - seed
      - world
      - data.episodes
    outs:
      - ${data.episodes.out_dir}
    metrics:
      - metrics/episodes.json:
          cache: false

  ingest:
    cmd: python pipelines/ingest.py
    deps:
      - pipelines/ingest.py
      - src/ehil/data/ingest.py
      - src/ehil/data/episode_format.py
      - ${data.ingest.input_dir}
    params:
      - data.ingest
    outs:
      - ${data.ingest.out_dir}
    metrics:
      - metrics/ingest.json:
          cache: false

  label:
    cmd: python pipelines/label.py
    deps:
      - pipelines/label.py
      - src/ehil/data/label.py
      - ${data.ingest.out_dir}
    params:
      - seed
      - data.label
    outs:
      - ${data.label.out_dir}
      - plots/label_timelines.png:
          cache: false
    metrics:
      - metrics/label.json:
          cache: false
    plots:
      - plots/phase_counts.csv:
          cache: false
          template: bar_horizontal
          x: frames
          y: phase
      - plots/state_counts.csv:
          cache: false
          template: bar_horizontal
          x: frames
          y: state
