# Model directives of the station's fixed world: floor, table, pile tray, two bins, the torso
# and the two WAM arms with their BarrettHands. Included by the scenarios in diagrams/.
#
# The ARM-S layout (docs/robot_facts.md section 5), in a world frame with +x toward the workspace,
# +y to the robot's left and z up from the floor. The RE2 model's shoulders sit 0.70 m apart,
# 0.35 m forward of the base axis and 1.192 m above the floor, with each joint-1 axis horizontal
# and pointing outward-forward at 45 deg; the WAM base plate is 0.346 m behind the shoulder along
# that axis. The table top is at 0.78 m (section 5.2); the pile area was brought to 0.40 m ahead
# of the shoulders (the USC target area is 0.8-1.2 m ahead) so that both arms reach all of it.
directives:
- add_model: {name: floor, file: package://rockgrasp_models/station/floor.sdf}
- add_weld: {parent: world, child: floor::floor}
- add_model: {name: table, file: package://rockgrasp_models/station/table.sdf}
- add_weld:
    parent: world
    child: table::table_top
    X_PC: {translation: [0.80, 0.0, 0.78]}
- add_model: {name: tray, file: package://rockgrasp_models/station/tray.sdf}
- add_weld:
    parent: table::table_top
    child: tray::tray
    X_PC: {translation: [-0.05, 0.0, 0.0]}
- add_model: {name: right_bin, file: package://rockgrasp_models/station/bin.sdf}
- add_weld:
    parent: table::table_top
    child: right_bin::bin
    X_PC: {translation: [-0.05, -0.45, 0.0]}
- add_model: {name: left_bin, file: package://rockgrasp_models/station/bin.sdf}
- add_weld:
    parent: table::table_top
    child: left_bin::bin
    X_PC: {translation: [-0.05, 0.45, 0.0]}
- add_model: {name: torso, file: package://rockgrasp_models/station/torso.sdf}
- add_weld: {parent: world, child: torso::torso}
- add_model: {name: right_wam, file: package://rockgrasp_models/wam/wam7.sdf}
- add_weld:
    parent: world
    child: right_wam::wam_base
    X_PC:
      translation: [0.1055, -0.1055, 1.1918]
      rotation: !Rpy {deg: [67.5, -90.0, 67.5]}
- add_model: {name: right_hand, file: package://rockgrasp_models/bh8/bh8.sdf}
- add_weld: {parent: right_wam::wam_tool, child: right_hand::bh_base}
- add_model: {name: left_wam, file: package://rockgrasp_models/wam/wam7.sdf}
- add_weld:
    parent: world
    child: left_wam::wam_base
    X_PC:
      translation: [0.1055, 0.1055, 1.1918]
      rotation: !Rpy {deg: [-67.5, -90.0, -67.5]}
- add_model: {name: left_hand, file: package://rockgrasp_models/bh8/bh8.sdf}
- add_weld: {parent: left_wam::wam_tool, child: left_hand::bh_base}
