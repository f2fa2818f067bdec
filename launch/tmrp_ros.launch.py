# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
Launch tmrp_register_node (ROS installs with launch_ros; pip installs use ``python -m tmrp_ros.ros.node``).

``ros2 launch tmrp_ros tmrp_ros.launch.py params_file:=/path/params.yaml namespace:=/camera``, with
``synthetic:=true`` to start the synthetic publisher too (and its extrinsic from config/synthetic.yaml).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    """The node, its parameter file and, on request, the synthetic publisher."""
    share = get_package_share_directory('tmrp_ros')
    params = LaunchConfiguration('params_file')
    namespace = LaunchConfiguration('namespace')
    synthetic = LaunchConfiguration('synthetic')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=os.path.join(share, 'config', 'tmrp_ros.yaml')),
        DeclareLaunchArgument('namespace', default_value=''),
        DeclareLaunchArgument('synthetic', default_value='false'),
        Node(
            package='tmrp_ros', executable='tmrp_synthetic_publisher', namespace=namespace,
            condition=IfCondition(synthetic), output='screen',
        ),
        Node(
            package='tmrp_ros', executable='tmrp_register_node', namespace=namespace, output='screen',
            parameters=[params], condition=UnlessCondition(synthetic),
        ),
        Node(
            package='tmrp_ros', executable='tmrp_register_node', namespace=namespace, output='screen',
            parameters=[params, os.path.join(share, 'config', 'synthetic.yaml')], condition=IfCondition(synthetic),
        ),
    ])
