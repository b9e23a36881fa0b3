# The rock pile of diagrams/rock_pile.yaml made of other natural shapes: 11 river stones, slabs
# and fractured blocks (rockgrasp_drake/station/stones.py), which the detector's default examples
# never saw. For generalisation: `rockgrasp experiment fig6 --scenario diagrams/stone_pile.yaml`.
name: stone_pile
seed: 0
# The physics: SAP at a 5 ms step, rocks colliding as their full hulls, and sleeping during an
# action too: a rock at rest is locked unless a robot link or a moving rock comes within 3 cm.
# Checked against the reference physics (`--physics reference`: 2 ms, every rock near the grasp
# awake for the whole action) on the same grasps: BENCHMARKS.md, "Sleeping during the action".
plant_config:
  time_step: 0.005
  discrete_contact_approximation: sap
  contact_model: hydroelastic_with_fallback
pile:
  kind: stones
  count: 11
  wake_gap: 0.03
# The world and the robot (ARM-S layout): see the file for the numbers and their sources.
directives:
- add_directives:
    file: package://rockgrasp_models/station/arm_s.dmd.yaml

# Home: each palm 55 cm ahead, 70 cm to its side and 1.05 m up, facing down, outside the
# camera's view of the pile (solved by IK once for each arm, collision-free; joint 5's range is
# not symmetric, so the left arm's solution is not the mirror image of the right's).
arms:
- wam: right_wam
  hand: right_hand
  home: [-1.599, -0.889, 0.069, 2.553, -1.458, 1.55, -2.187]
- wam: left_wam
  hand: left_hand
  home: [-1.49, -0.422, -0.033, 2.487, -1.489, 1.55, -0.281]

# The SR4000 on the sensor head (docs/robot_facts.md sections 3.1 and 5.3): 176 x 144 pixels,
# 43.6 x 34.6 deg, depth only, 30 MHz (0.1-5.0 m), about 1.78 m above the floor, looking down
# at the pile centre 1.13 m away. Drake's camera frame: +z forward, +x right, +y down.
camera:
  name: tof
  width: 176
  height: 144
  focal: !FovDegrees {x: 43.6, y: 34.6}
  z_near: 0.1
  z_far: 5.0
  clipping_near: 0.05
  clipping_far: 10.0
  fps: 10.0
  rgb: false
  depth: true
  renderer_name: vtk
  renderer_class: !RenderEngineVtkParams {}
  X_PB:
    base_frame: world
    translation: [0.18, 0.0, 1.78]
    rotation: !Rpy {deg: [-149.816, 0.0, -90.0]}
