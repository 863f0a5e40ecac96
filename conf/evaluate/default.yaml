# Stage evaluate_online: closed-loop trials in the pouring world, from camera frames only.
# The world renders at world.resolution (as recorded); the runtime resizes as ingest does.
out_dir: data/online
workers: 2
seed: 50000  # trial t of scene s uses world seed seed + 100 s + t; EHIL and BC get the same trials
videos_per_suite: 1  # annotated videos of the first trials of each suite and method
suites: [success, adaptability, manipulability, robustness, drawn]  # the product's; the lambda suite is the laboratory's
success:  # the paper's Table II: seen scenes 17-20, unseen 21-24
  seen_scenes: [17, 18, 19, 20]
  unseen_scenes: [21, 22, 23, 24]
  trials_per_scene: 20  # issue 12: at least 20 per scene, every method on the same trials
adaptability:  # Table IV. A: target not empty at the start (initial state k); B: drink/ice added at k1 up to k2
  trials_per_case: 10  # issue 12: at least 10 per case
  cases:
    - {case: C1, scene: 17, initial_state: 5}
    - {case: C2, scene: 18, initial_state: 2}
    - {case: C3, scene: 19, initial_state: 3}
    - {case: C4, scene: 27, initial_state: 2}
    - {case: C5, scene: 7, k1: 2, k2: 3, kind: drink}
    - {case: C6, scene: 19, k1: 3, k2: 5, kind: ice}
    - {case: C7, scene: 31, k1: 2, k2: 3, kind: drink}
    - {case: C8, scene: 33, k1: 3, k2: 4, kind: ice}
manipulability:  # Table V: a goal volume below capacity, by s_goal, no retraining
  trials_per_case: 5
  cases:
    - {scene: 28, goal_ml: 90}
    - {scene: 32, goal_ml: 70}
    - {scene: 32, goal_ml: 110}
    - {scene: 34, goal_ml: 90}
    - {scene: 34, goal_ml: 130}
drawn:  # issue 38: scenes nobody designed for, drawn from ehil/vocabulary/scenes.yaml's ranges (an id is its seed)
  draw: report  # report: run only to report; design: the draw developers may look at (the laboratory's)
  scenes: 40  # the draw's first scenes, ids first .. first + scenes - 1 of its band (report 2000-2999)
  trials_per_scene: 4  # world seeds seed + 100 id + t: no trial of another draw or of the catalogue has one
ablation:  # the laboratory's stage `ablation` (research/dvc.yaml): every method on the product's trials
  out_dir: data/ablation
  suites: [success, adaptability, lambda]
  methods: null  # null: the paper's and every preset of conf/method (ehil.policy.methods.known_methods)
rule_ablation:  # the laboratory's stage rule_ablation (research/dvc.yaml): each of the method's rules left out in turn
  out_dir: data/rule_ablation
  method: ehil_fill_tilt_on  # the shipped method
  beside: [ehil]  # on the same trials: the paper's EHIL
  draw: design  # rules are chosen on what developers may look at: never the report draw
  scenes: 40
  trials_per_scene: 4
  # the same scenes started part-full, one pour each per situation (world seeds +50, +51, ... of each scene): Table IV's
  # kinds, where the draw's pours from empty never ask for tilt_back (docs/fill_controller.md, "Pours that start part-full")
  part_full:
    - {case: A2, initial_state: 2}  # Situation A: the target starts in the middle of state 2
    - {case: A3, initial_state: 3}
    - {case: B23, kind: drink, k1: 2, k2: 3}  # Situation B: at state 2, drink lifts the level to state 3
  # other design scenes, whose source holds so little drink that it starts to pour only above 1.19 rad (approaching's
  # highest demonstrated tilt is 1.205): the draw's first scenes hold none, and tilt_on is for them (fill_controller.md,
  # "A source that pours only further over"). 1260-1999: no round of aggregation pours them. 61 scenes, 2 pours each.
  steep_source: {first: 1260, last: 1999, above_rad: 1.19, pours: 2}
lambda_ablation:  # closed-loop success against lambda (EHIL), in the laboratory's stage ablation
  lambdas: [0.0, 0.1, 0.2, 0.3, 0.4]
  scenes: [21, 22, 23, 24]
  trials_per_scene: 2
robustness:  # beyond the paper: the success suite's scenes under what no recording has (ehil.sim.render):
  # lighting: its level x0.6 or x1.35 on top of the usual 0.85-1.12, its colour's spread 0.12 instead of 0.04;
  # camera_shift: the camera moved 1.5-2.5 cm sideways, turned 3-5 degrees and zoomed out to 0.85-0.92;
  # a real camera's pipeline (issue 38): mjpeg (JPEG quality 30-50 each frame), auto_exposure (brightness
  # x (1 +- 0.10-0.20), a 2-5 s sine), sensor_noise (2-3 times the usual noise), frame_delay (1-2 steps late);
  # none: the same seeds undisturbed, what each case is read against
  scenes: [17, 18, 19, 20, 21, 22, 23, 24]
  perturbations: [none, lighting, camera_shift, mjpeg, auto_exposure, sensor_noise, frame_delay]
  trials_per_case: 5  # per scene and perturbation (1-20): world seeds seed + 100 s + 80 + t
diagnose:  # stage diagnose: the ladder on the success suite's trials (operator, oracle EHIL rungs, EHIL, BC)
  out_dir: data/diagnose
