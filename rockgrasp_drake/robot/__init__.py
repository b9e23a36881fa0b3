"""The robot: what a real one would run, reading only the depth image, the camera pose and its
own joints and models: perception, the k-NN detector, the hand-closing planner, the grasp
selectors and one choice within a budget, arm motion (docs/architecture.md, "The walls")."""
