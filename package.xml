<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>riskmonitor_ros</name>
  <version>0.1.0</version>
  <description>
    RiskMonitor for ROS 2: reads an end-to-end planner's plan and motion tokens and estimates,
    every frame, the probability of a collision along the plan; publishes risk and a brake command.
  </description>
  <maintainer email="maintainers@users.noreply.github.com">riskmonitor_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Exactly what riskmonitor_ros and its launch file import at run time
       (test/unit/test_package_manifest.py checks it). The benchmark world, riskmonitor_bench,
       is not part of the vehicle package: pip install '.[sim]' in a source checkout. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <!-- Not in rosdep's default keys: install with pip (see README): torch==2.13.0, mcap,
       mcap-ros2-support, safetensors; for backend onnxruntime and `riskmonitor export`
       (optional, the onnx extra): onnx, onnxruntime, onnxscript; for score and sim generate
       on a Ray cluster (optional, the cluster extra): ray; for watch with Foxglove (optional,
       the viz extra): foxglove-sdk. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
