<?xml version="1.0"?>
<!-- A ROS package holding the drive macro of tests/data/planar_2r.urdf.xacro,
     found by $(find ptpopt_test_arm) through --package-path tests/data/packages. -->
<package format="3">
  <name>ptpopt_test_arm</name>
  <version>0.0.0</version>
  <description>Test fixture of ptpopt: a xacro macro for one drive.</description>
  <maintainer email="dev@example.com">ptpopt developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
