<?xml version="1.0"?>
<package format="2">
  <name>leeps_a1</name>
  <version>0.1.0</version>
  <description>Unitree A1 model for leeps_drake, written from a1_parameters.yaml.</description>
  <maintainer email="dev@leeps-drake">leeps_drake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
