# Stage explain (paper Section III-D): failure prediction, perturbations, Grad-CAM, failure traces.
out_dir: data/explain
min_run: 3  # frames: a per-frame decision lasting less is flicker, not a broken logic (criteria 1-3)
max_jump: 3  # criterion 3: a state jump larger than this between two frames
roi: [0.40, 0.30, 0.92, 1.0]  # region of interest (the target), fractions of the frame: x0, y0, x1, y1
prediction:  # fourth experiment: predict from a demonstration, then run closed loop
  seed: 70000
  repeats: 1
  methods: [ehil, ehil_fill_tilt_on]  # each predicted and scored on the same pours: the paper's EHIL and the shipped variant
  goal_quantile: 0.95  # criterion 4: F2's goal transition off by more than this quantile of held-out demonstrations' |offset|
  rehearsals: 5  # criterion 5: pours of the task in the world before the scored one; fewer than half succeed: failure
  rehearsal_seed: 72000  # its pours' seeds: rehearsal_seed + 7919 r + scene (the scored pour's: seed + 7919 (repeat + 1) + scene)
  tasks:
    - {scene: 16}
    - {scene: 17, initial_fill_fraction: 0.3}  # drink (the paper: milk) in the target at the start
    - {scene: 18}
    - {scene: 19}
    - {scene: 20}
    - {scene: 25}
    - {scene: 26}
    - {scene: 27}
    - {scene: 28}
    - {scene: 29, perturbations: [camera_shift]}
  # Issue 38: tasks nobody designed for, enough of them for each criterion's precision and recall:
  # one empty-target pour into each of the first `scenes` scenes of the draw (null: none)
  drawn: {draw: report, scenes: 40}
perturbations:  # fifth experiment: one pour replayed with a disturbance in view
  scene: 20
  seed: 71000
  cases: [stirring_stick_milk, hand, plate, occluder]
  frames: 3  # Grad-CAM frames per case
traces:
  graphs: 6  # failed closed-loop trials whose logical graph is drawn (all get a JSON trace)
