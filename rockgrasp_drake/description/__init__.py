"""What the robot and the simulated world both know: the scenario (YAML), the robot's model
files and numbers, the model directives and the camera's intrinsics. Neither ground truth nor
Drake systems live here (see ``docs/architecture.md``)."""
