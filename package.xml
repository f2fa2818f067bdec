<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tmrp_ros</name>
  <version>0.1.0</version>
  <description>
    Registers a low-resolution depth image, and any modality measured in its raster (IR, thermal, labels), into a
    high-resolution camera by Triangle-Mesh-Rasterization-Projection (TMRP): dense, occlusion-aware, any sensor pair.
  </description>
  <maintainer email="tmrp-ros@example.org">The tmrp_ros Authors</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <!-- numba has no rosdep key: pip install numba (or pip install . in the workspace venv) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
