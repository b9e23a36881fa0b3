# Named physics: each top-level key is an override of a scenario (merged into it key by key, as
# `--scenario-text` is), chosen with `--physics NAME` on every command that simulates.
#
# reference: the configuration the product ran before it was made faster, that every faster
# physics is checked against on the same grasps (`rockgrasp experiment physics`, BENCHMARKS.md):
# SAP at a 2 ms step with hydroelastic contact and point-contact fallback (docs/drake_notes.md,
# "Physics"), objects colliding as their full hulls (no coarse hull), and every object near the
# grasp awake for the whole action (no sleeping during an action).
reference:
  plant_config:
    time_step: 0.002
    discrete_contact_approximation: sap
    contact_model: hydroelastic_with_fallback
  pile:
    collision_vertices: null
    wake_gap: null
