# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS layer: the node and the synthetic publisher (rclpy shells), and the ROS-free pieces they stand on.

:mod:`.node` (tmrp_register_node), :mod:`.synthetic_publisher` (tmrp_synthetic_publisher), :mod:`.msgconv`
(sensor_msgs <-> numpy, ROS-free), :mod:`.params` (the one parameter schema, ROS-free, shared with the bag tool),
:mod:`.launching` (local-only ROS environments and processes for the demo, tests and benchmarks). Importing this
package imports no ROS; only node and synthetic_publisher import rclpy.
"""
