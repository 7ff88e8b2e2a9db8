<?xml version="1.0"?>
<package format="3">
  <name>dexter_msgs</name>
  <version>0.1.0</version>
  <description>The messages between the dexter planner and its robots: plans out, status back.</description>
  <maintainer email="dev@dexter-robotics.invalid">dexter</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
