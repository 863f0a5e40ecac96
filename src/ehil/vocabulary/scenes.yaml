# Scenes of the paper: Table I (1-20, demonstrations) and Table II (21-34, unseen).
# Dimensions in cm, varied a little per scene so capacity is not a constant per size class
# (small < 100 ml, medium 100-150 ml, big > 150 ml; scenes 28, 32 and 34 keep the capacities
# the paper's Table V states: 150, 130 and 150 ml). capacity_ml is derived, written for reading.
scenes:
  - {id: 1, split: seen, shape: bowl, size: small, color: black, drink: coffee, drink_color: brown, dims_cm: {rim_radius: 4.62, height: 2.63}, capacity_ml: 97.7}
  - {id: 2, split: seen, shape: cone, size: medium, color: green, drink: tea, drink_color: green, dims_cm: {r_bottom: 2.02, r_top: 3.45, height: 5.06}, capacity_ml: 121.6}
  - {id: 3, split: seen, shape: cylinder, size: big, color: pink, drink: coffee, drink_color: brown, dims_cm: {radius: 3.37, height: 5.85}, capacity_ml: 208.7}
  - {id: 4, split: seen, shape: cylinder, size: big, color: yellow, drink: tea, drink_color: green, dims_cm: {radius: 3.5, height: 5.88}, capacity_ml: 226.3}
  - {id: 5, split: seen, shape: cylinder, size: big, color: orange, drink: coffee, drink_color: brown, dims_cm: {radius: 3.56, height: 6.26}, capacity_ml: 249.2}
  - {id: 6, split: seen, shape: cone, size: medium, color: pink, drink: coffee, drink_color: brown, dims_cm: {r_bottom: 2.08, r_top: 3.38, height: 4.89}, capacity_ml: 116.7}
  - {id: 7, split: seen, shape: cylinder, size: big, color: pink, drink: coffee, drink_color: brown, dims_cm: {radius: 3.63, height: 5.86}, capacity_ml: 242.6}
  - {id: 8, split: seen, shape: bowl, size: small, color: pink, drink: coffee, drink_color: brown, dims_cm: {rim_radius: 4.64, height: 2.59}, capacity_ml: 96.7}
  - {id: 9, split: seen, shape: cone, size: medium, color: blue, drink: tea, drink_color: orange, dims_cm: {r_bottom: 2.03, r_top: 3.55, height: 4.87}, capacity_ml: 122.0}
  - {id: 10, split: seen, shape: cone, size: medium, color: green, drink: tea, drink_color: orange, dims_cm: {r_bottom: 1.9, r_top: 3.4, height: 4.81}, capacity_ml: 109.0}
  - {id: 11, split: seen, shape: cylinder, size: big, color: blue, drink: juice, drink_color: orange, dims_cm: {radius: 3.49, height: 5.99}, capacity_ml: 229.2}
  - {id: 12, split: seen, shape: cone, size: medium, color: yellow, drink: coffee, drink_color: black, dims_cm: {r_bottom: 2.03, r_top: 3.58, height: 4.96}, capacity_ml: 125.7}
  - {id: 13, split: seen, shape: bowl, size: small, color: pink, drink: coffee, drink_color: black, dims_cm: {rim_radius: 4.33, height: 2.43}, capacity_ml: 79.1}
  - {id: 14, split: seen, shape: cone, size: medium, color: blue, drink: juice, drink_color: orange, dims_cm: {r_bottom: 2.0, r_top: 3.38, height: 5.11}, capacity_ml: 118.7}
  - {id: 15, split: seen, shape: cylinder, size: big, color: orange, drink: tea, drink_color: green, dims_cm: {radius: 3.45, height: 6.07}, capacity_ml: 227.0}
  - {id: 16, split: seen, shape: cone, size: medium, color: green, drink: coffee, drink_color: black, dims_cm: {r_bottom: 2.02, r_top: 3.59, height: 5.19}, capacity_ml: 131.6}
  - {id: 17, split: seen, shape: cylinder, size: big, color: pink, drink: coffee, drink_color: black, dims_cm: {radius: 3.6, height: 6.02}, capacity_ml: 245.1}
  - {id: 18, split: seen, shape: bowl, size: small, color: black, drink: tea, drink_color: green, dims_cm: {rim_radius: 4.48, height: 2.36}, capacity_ml: 81.3}
  - {id: 19, split: seen, shape: bowl, size: small, color: pink, drink: juice, drink_color: orange, dims_cm: {rim_radius: 4.7, height: 2.45}, capacity_ml: 92.7}
  - {id: 20, split: seen, shape: cone, size: medium, color: yellow, drink: tea, drink_color: green, dims_cm: {r_bottom: 1.93, r_top: 3.42, height: 4.93}, capacity_ml: 113.7}
  - {id: 21, split: unseen, shape: bowl, size: small, color: pink, drink: tea, drink_color: green, dims_cm: {rim_radius: 4.38, height: 2.4}, capacity_ml: 79.6}
  - {id: 22, split: unseen, shape: cylinder, size: big, color: blue, drink: coffee, drink_color: black, dims_cm: {radius: 3.48, height: 6.18}, capacity_ml: 235.1}
  - {id: 23, split: unseen, shape: cone, size: medium, color: white, drink: tea, drink_color: green, dims_cm: {r_bottom: 2.05, r_top: 3.37, height: 4.88}, capacity_ml: 114.8}
  - {id: 24, split: unseen, shape: bowl, size: small, color: green, drink: juice, drink_color: orange, dims_cm: {rim_radius: 4.6, height: 2.6}, capacity_ml: 95.6}
  - {id: 25, split: unseen, shape: bowl, size: small, color: blue, drink: tea, drink_color: green, dims_cm: {rim_radius: 4.41, height: 2.58}, capacity_ml: 87.8}
  - {id: 26, split: unseen, shape: bowl, size: small, color: grey, drink: juice, drink_color: orange, dims_cm: {rim_radius: 4.3, height: 2.62}, capacity_ml: 85.5}
  - {id: 27, split: unseen, shape: cylinder, size: big, color: green, drink: coffee, drink_color: black, dims_cm: {radius: 3.41, height: 5.9}, capacity_ml: 215.5}
  - {id: 28, split: unseen, shape: cylinder, size: big, color: blue, drink: coffee, drink_color: brown, dims_cm: {radius: 2.95, height: 5.49}, capacity_ml: 150.1}
  - {id: 29, split: unseen, shape: cylinder, size: big, color: orange, drink: coffee, drink_color: black, dims_cm: {radius: 3.5, height: 5.78}, capacity_ml: 222.4}
  - {id: 30, split: unseen, shape: cone, size: medium, color: white, drink: coffee, drink_color: black, dims_cm: {r_bottom: 1.92, r_top: 3.4, height: 4.79}, capacity_ml: 109.2}
  - {id: 31, split: unseen, shape: bowl, size: small, color: grey, drink: coffee, drink_color: brown, dims_cm: {rim_radius: 4.37, height: 2.57}, capacity_ml: 86.0}
  - {id: 32, split: unseen, shape: cone, size: medium, color: blue, drink: coffee, drink_color: brown, dims_cm: {r_bottom: 2.0, r_top: 3.45, height: 5.43}, capacity_ml: 129.7}
  - {id: 33, split: unseen, shape: bowl, size: small, color: green, drink: juice, drink_color: orange, dims_cm: {rim_radius: 4.68, height: 2.46}, capacity_ml: 92.4}
  - {id: 34, split: unseen, shape: cylinder, size: big, color: yellow, drink: tea, drink_color: orange, dims_cm: {radius: 2.95, height: 5.49}, capacity_ml: 150.1}

# Scenes drawn, not listed (issue 38): a drawn scene's id is the seed its parameters are drawn
# from, so a worker, a trace and a report name it by its id alone. Ids of a draw lie in its band;
# the design draw is what developers may look at and tune on, the report draw is run only to
# report. The bands are disjoint, so no design trial shares a scene, a draw seed or a world seed
# (seed + 100 id + i, i < 100) with a report trial or with a catalogue scene's trial.
#
# design_tables is a second design draw, its scenes drawn within Tables I and II themselves (each
# dimension within the catalogue's range for its shape, a container colour and a drink the
# catalogue names, the source drawn per trial as for a catalogue scene): a design twin of the
# paper's suites, whose scenes lie that close to the demonstrations'. Designs decided on the wide
# draw alone twice gained on the report draw and lost on the paper's unseen scenes
# (docs/fill_controller.md), so a candidate is measured on both design draws.
draws:
  design: {first: 1000, last: 1999}
  report: {first: 2000, last: 2999}
  design_tables: {first: 3000, last: 3999, within: catalogue}
# The ranges each parameter is drawn from, uniform. Each covers Tables I and II (the catalogue's
# range in the comment) and exceeds it by about a third of its width or more on each side, as a
# user's own containers would: the paper's 34 are one lab's crockery.
ranges:
  shapes: [bowl, cone, cylinder]  # the three shapes of Tables I and II, equally likely
  dims_cm:
    bowl: {rim_radius: [3.8, 5.2], height: [2.0, 3.2]}  # catalogue 4.30-4.70, 2.36-2.63
    cone: {r_bottom: [1.6, 2.4], r_top: [3.0, 4.0], height: [4.2, 6.0]}  # 1.90-2.08, 3.37-3.59, 4.79-5.43
    cylinder: {radius: [2.6, 4.0], height: [4.8, 7.0]}  # 2.95-3.63, 5.49-6.26
  # Container colour in HSV (OpenCV's scale: hue 0-179, saturation and value 0-255): every hue, from
  # greyish to vivid, from near black to near white (the catalogue's eight colours lie inside).
  container_hsv: {hue: [0, 179], saturation: [0, 230], value: [35, 240]}
  # The drink, its colour around the drink's usual one (BGR, as the renderer draws): each channel
  # drawn within +-jitter of the base. Milk is beyond the paper's drinks (coffee, tea, juice).
  drinks:
    coffee: {bgr: [30, 60, 100], jitter: 25}
    tea: {bgr: [60, 140, 150], jitter: 45}
    juice: {bgr: [30, 130, 230], jitter: 30}
    milk: {bgr: [232, 238, 242], jitter: 10}
  # Drink in the source cup as a multiple of the target's capacity (the world caps it at 92 % of the
  # cup): the catalogue's scenes draw 1.5-1.8 per trial; a drawn scene fixes its own.
  source_ratio: [1.2, 2.2]
