<?xml version="1.0"?>
<!-- ROS-style package manifest: lets Drake's PackageMap resolve package://rockgrasp_models/...
     (PackageMap.AddPackageXml("models/package.xml")). -->
<package format="2">
  <name>rockgrasp_models</name>
  <version>0.1.0</version>
  <description>
    Self-authored primitive-shape SDFormat models for rockgrasp-drake: Barrett WAM 7-DOF arm
    (wam/wam7.sdf) and BarrettHand BH8 (bh8/bh8.sdf), built from the numbers in
    docs/robot_facts.md.
  </description>
  <maintainer email="rockgrasp@example.invalid">rockgrasp-drake</maintainer>
  <license>BSD-3-Clause</license>
</package>
