"""The jobs: a clearing episode, a grasp trial from a saved settled pile, a scene, a collection of
labelled examples and the default example set, the viewer's layout, a snapshot of the station
(docs/architecture.md, the layer under the experiments)."""
