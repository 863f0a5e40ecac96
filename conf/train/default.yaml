# Optimisation (paper: Adam, lr 1e-4, batch 20; the default profile trains faster on CPUs).
out_dir: models               # DVC outputs: models/<hierarchy>/model.pt
checkpoints_dir: checkpoints  # Lightning checkpoints, kept; a stopped training resumes from last.ckpt
batch_size: 64
lr: 1.0e-3
lr_schedule: cosine  # or constant (the paper)
weight_decay: 0.0
num_workers: 0
# The layout of images in memory while training: contiguous (NCHW, torch's default) or channels_last
# (NHWC). The two sum in another order, so they train other networks; benchmarks/channels_last.py
# measures their speed on this machine.
memory_format: contiguous
# Lightning's precision where the training runs on a CUDA GPU (trainer.accelerator auto or gpu and
# one is there); null keeps trainer.precision. CPUs always train at trainer.precision.
gpu_precision: null
frame_stride: 8  # train on every 8th frame: neighbouring frames of a pour are nearly the same picture
augment:  # the world's per-episode nuisances: lighting level and tint, camera pose
  brightness: 0.2
  contrast: 0.2
  color: 0.1
  shift_px: 5
epochs:
  phase: 6
  state: 24  # F2 reads the fill level to 1/8 of the capacity: it needs the longest training
  state_target: 24  # F2 on the target's view (method ehil_target_view), as long as F2
  action: 30
  bc: 6
  fill: 6  # the fill network (method ehil_fill_stop), from the target-view F2's trunk
  fill_dagger: 2  # the fill network again after a round of aggregation (method ehil_fill_dagger), from fill's weights
  fill_dagger2: 2  # and after a second round (method ehil_fill_reckon_dagger2), from fill_dagger's, as many as round 1
  fill_dagger3: 2  # and after a third (method ehil_fill_lead_dagger3), from fill_dagger2's, as many again
  fill_dagger4: 2  # and after a fourth, on drawn scenes, from fill_dagger3's, as many again
  fill_dagger5: 2  # and after a fifth, on drawn bowls (the shipped method), from fill_dagger4's, as many again
bc_horizon_s: 0.4  # BC's target: the tilt this far ahead (the tilt now is visible; the next pose is the action)
action_phases: [1, 2]  # F3 acts in pouring and slowing down (Algorithm 2); approach/leave use fixed velocities
fill:  # stage train_fill: the fill network of method ehil_fill_stop (V / V_all from the target's view)
  init_from: state_target  # its trunk starts as this network's (which already reads the fill there)
  frame_stride: 4  # twice F2's frames: the fill changes between frames F2 calls the same state
  lr: 3.0e-4
  top_fill: 0.8  # frames at least this full ...
  top_weight: 4.0  # ... weigh this much more in the loss: the stop is decided there
  augment:  # on top of train.augment, for the fill network alone
    # The unseen scenes pair containers and drinks in colours no demonstration paired (Table II: a
    # pink bowl with green tea, a white cone); in half the training frames the colour channels come
    # in a random order, so the network meets other pairings of the same shapes and fills.
    permute_channels: 0.5
fill_dagger:  # stages aggregate_fill and train_fill_dagger: a round of data aggregation (DAgger) for the fill network
  init_from: fill  # it starts as train_fill's network ...
  lr: 1.0e-4  # ... so a third of train_fill's rate: it adapts a trained network, on the same demonstrations
  earlier_rollouts: []  # the first round: no earlier rounds' frames
  rollouts:  # stage aggregate_fill: the learner's own pours in the world, each frame labelled by the target's true fill
    out_dir: data/fill_rollouts
    method: ehil_fill_stop  # the controller whose visits are kept (DAgger runs the learner's policy)
    scenes: ${data.label.train_scenes}  # the training scenes only: the suites' unseen scenes stay unseen
    trials_per_scene: 4
    seed_offset: 500  # world seeds seed + 100 scene + 500 + i: no suite's (they use offsets below 100)
    keep_stride: 4  # every 4th step, as train_fill's frame_stride ...
    keep_above: 0.8  # ... and every step at least this full (train.fill.top_fill: where the stop is decided)
fill_dagger2:  # stages aggregate_fill2 and train_fill_dagger2: a second round (method ehil_fill_reckon_dagger2)
  init_from: fill_dagger  # it starts as round 1's network ...
  lr: 1.0e-4  # ... at round 1's rate, on the demonstrations and every round's frames (DAgger keeps them all)
  earlier_rollouts:
    - ${train.fill_dagger.rollouts.out_dir}
  rollouts:  # stage aggregate_fill2: as round 1's, with the controller that pours best on round 1's network
    out_dir: data/fill_rollouts2
    method: ehil_fill_reckon
    scenes: ${data.label.train_scenes}
    trials_per_scene: 4
    seed_offset: 600  # world seeds seed + 100 scene + 600 + i: neither round 1's (500-503) nor a suite's
    keep_stride: 4
    keep_above: 0.8
fill_dagger3:  # stages aggregate_fill3 and train_fill_dagger3: a third round (method ehil_fill_lead_dagger3)
  init_from: fill_dagger2  # it starts as round 2's network ...
  lr: 1.0e-4  # ... at the earlier rounds' rate, on the demonstrations and every round's frames
  earlier_rollouts:
    - ${train.fill_dagger.rollouts.out_dir}
    - ${train.fill_dagger2.rollouts.out_dir}
  rollouts:  # stage aggregate_fill3: ehil_fill_lead on round 2's network, in the deployment's situations too
    out_dir: data/fill_rollouts3
    method: ehil_fill_lead
    scenes: ${data.label.train_scenes}
    trials_per_scene: 4
    seed_offset: 700  # world seeds seed + 100 scene + 700 + i: no earlier round's (500-503, 600-603) nor a suite's
    keep_stride: 4
    keep_above: 0.8
    # The i-th rollout of a scene pours in situations[i % 4] (Table IV's, drawn per rollout from its world
    # seed): an empty target; one not empty at the start (in state 2..N-3); drink, or ice, added at state
    # 2..4 lifting the level one or two states. Rounds 1 and 2 poured into empty targets alone.
    situations: [empty, initial, drink, ice]
  augment:  # on top of train.fill.augment, for round 3's training alone
    # Another camera pose: a camera bumped or remounted turns a few degrees and moves a few centimetres,
    # and a network trained at one pose reads the fill line's height in pixels (ehil.training.data.
    # camera_pose). The robustness suite's camera_shift (ehil.sim.render) turns the camera 3-5 degrees,
    # moves it 1.5-2.5 cm (about a fifth of the target's view) and zooms to 0.85-0.92; here up to 5
    # degrees, 0.85-1.05 and 0.15 of the view each way.
    camera: {rotate_deg: 5, zoom: [0.85, 1.05], shift: 0.15}
    # A real camera's pipeline (issue 38): the robustness suite's mjpeg (JPEG quality 30-50) cost the
    # shipped method 0.20 trained without it, its sensor_noise (2-3 times the usual 1.5-4 grey levels)
    # 0.10. Here, set before a trial ran and wider than either: half the frames a JPEG of quality
    # 20-90, half with noise of 0-12 grey levels (ehil.training.data.CameraPipeline).
    jpeg: {p: 0.5, quality: [20, 90]}
    noise: {p: 0.5, sigma: [0.0, 12.0]}
fill_dagger4:  # stages aggregate_fill4 and train_fill_dagger4: a fourth round, on drawn scenes (issue 38; the shipped method's)
  # The design draw's misses were the fill reading on containers and drinks no training scene has
  # (milk 1/20, cylinders 21/44 on the laboratory's design trials). Here the shipped rules pour
  # drawn scenes of the design draw that no design trial pours; the laboratory's drawn_fill_round
  # decided it, on the design draw, before any report trial ran (docs/fill_controller.md).
  init_from: fill_dagger3  # it starts as round 3's network ...
  lr: 1.0e-4  # ... at the earlier rounds' rate, on the demonstrations and every round's frames
  earlier_rollouts:
    - ${train.fill_dagger.rollouts.out_dir}
    - ${train.fill_dagger2.rollouts.out_dir}
    - ${train.fill_dagger3.rollouts.out_dir}
  rollouts:  # stage aggregate_fill4: the shipped rules on round 3's network, in drawn scenes
    out_dir: data/fill_rollouts4
    method: ehil_fill_ends_pour_dagger3
    # Design-draw scenes 1100-1179: the design trials pour the band's first evaluate.rule_ablation.scenes
    # (1000-1039), and the report draw is never poured (ehil.evaluation.aggregate.round_scenes).
    scenes: {draw: design, first: 1100, count: 80}
    trials_per_scene: 2
    seed_offset: 800  # world seeds seed + 100 scene + 800 + i: no earlier round's (500-703), no suite's
    keep_stride: 4
    keep_above: 0.8
    situations: [empty, initial]  # an empty target, then one not empty at the start
  augment: ${train.fill_dagger3.augment}  # round 3's camera pose, JPEG and noise, as the laboratory's round trained
fill_dagger5:  # stages aggregate_fill5 and train_fill_dagger5: a fifth round, on drawn bowls (issue 38; the shipped method's)
  # On design trials the shipped rules on round 4's network poured bowls least (140/230, cones 168/199,
  # cylinders 111/133), the reading 0.03 of the capacity above the truth on average; a bowl's last tenth is
  # 1-3 pixels high at 320x240. The laboratory's drawn_fill_round ran this round first, with these settings
  # (docs/fill_controller.md, "Bowls"): on the 562 design trials +0.060 [+0.034, +0.087], on the draw within
  # Tables I and II -0.013 [-0.044, +0.019]; it passes design_screen's rule.
  init_from: fill_dagger4  # it starts as round 4's network ...
  lr: 1.0e-4  # ... at the earlier rounds' rate, on the demonstrations and every round's frames
  earlier_rollouts:
    - ${train.fill_dagger.rollouts.out_dir}
    - ${train.fill_dagger2.rollouts.out_dir}
    - ${train.fill_dagger3.rollouts.out_dir}
    - ${train.fill_dagger4.rollouts.out_dir}
  rollouts:  # stage aggregate_fill5: the shipped rules on round 4's network, in drawn bowls
    out_dir: data/fill_rollouts5
    method: ehil_fill_tilt_on_dagger4
    # The design draw's first 80 bowls that no design trial pours: 1040-1099, then from 1260 on without
    # rule_ablation's steep sources (the design trials are 1000-1039 and those; round 4 poured 1100-1179,
    # and the design measurement above scenes 1180-1259). The report draw is never poured.
    scenes: [1040, 1044, 1046, 1047, 1051, 1053, 1054, 1060, 1067, 1068, 1070, 1079, 1084, 1088, 1089, 1090, 1095,
             1097, 1099, 1269, 1270, 1274, 1279, 1281, 1284, 1291, 1294, 1297, 1299, 1307, 1312, 1314, 1318, 1322,
             1323, 1326, 1330, 1332, 1334, 1336, 1340, 1347, 1351, 1362, 1364, 1365, 1373, 1374, 1375, 1376, 1381,
             1383, 1389, 1393, 1394, 1395, 1400, 1402, 1405, 1408, 1413, 1416, 1421, 1425, 1430, 1431, 1435, 1437,
             1441, 1448, 1449, 1452, 1456, 1463, 1464, 1465, 1466, 1469, 1470, 1480]
    trials_per_scene: 2
    # World seeds seed + 100 scene + 900 + i: no suite's or design trial's. Scene 1099's two are round 4's
    # scene 1100's (another scene with the same nuisances: lighting, noise, camera jitter), as the laboratory measured it.
    seed_offset: 900
    keep_stride: 4
    keep_above: 0.8
    situations: [empty, initial]  # an empty target, then one not empty at the start
  augment: ${train.fill_dagger3.augment}  # round 3's camera pose, JPEG and noise, as rounds 3 and 4 trained
