<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>freewrist</name>
  <version>0.1.0</version>
  <description>Control software of a free-wrist comanipulator holding an endocavity ultrasound probe:
    kinematics, hardware abstraction, 1 kHz torque loop, online estimators of the interaction matrix, tip targeting.</description>
  <maintainer email="freewrist@example.org">freewrist developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>cmake</buildtool_depend>
  <depend>eigen</depend>
  <depend>orocos_kdl</depend>
  <test_depend>gtest</test_depend>

  <export>
    <build_type>cmake</build_type>
  </export>
</package>
