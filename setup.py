# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""Build for both colcon (ament_python) and pip."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'tmrp_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    description='TMRP depth (and IR, thermal, label) registration into a high-resolution camera, for ROS 2.',
    license='Apache-2.0',
    python_requires='>=3.10',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={PACKAGE: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.py')),
    ],
    # No ros-* wheels here: users of an apt ROS install have rclpy and the messages already.
    install_requires=['setuptools', 'numpy>=1.24', 'numba>=0.59', 'opencv-python-headless>=4.8', 'pyyaml'],
    # rosbags is pure Python and small: the bag tool (tmrp_bag) works in any install
    extras_require={
        'ros': [
            'ros-kilted-rclpy[fastrtps]',
            'ros-kilted-sensor-msgs',
            'ros-kilted-diagnostic-msgs',
        ],
        'bag': ['rosbags>=0.11'],
        'k4a': ['av>=12'],
        # librealsense's align as a peer in the bench and the agreement test (its wheel needs libusb-1.0)
        'peers': ['pyrealsense2>=2.55'],
        # tmrp_bag register-many: many bags on dask.distributed (a LocalCluster, or a cluster's scheduler)
        'fleet': ['dask[distributed]>=2024.1'],
        'test': ['pytest>=8', 'mypy>=1.10', 'ruff>=0.6'],
    },
    zip_safe=True,
    entry_points={
        'console_scripts': [
            'tmrp_register_node = tmrp_ros.ros.node:main',
            'tmrp_synthetic_publisher = tmrp_ros.ros.synthetic_publisher:main',
            'tmrp_demo = tmrp_ros.tools.demo:main',
            'tmrp_bench = tmrp_ros.bench.core:main',
            'tmrp_bag = tmrp_ros.bag.cli:main',
            'tmrp_k4a_calibration = tmrp_ros.tools.k4a:calibration_main',
            'tmrp_k4a_register = tmrp_ros.tools.k4a:register_main',
            'tmrp_e2e_bench = tmrp_ros.bench.e2e:main',
            'tmrp_ros_precompile = tmrp_ros.tools.precompile:main',
            'tmrp_soak = tmrp_ros.bench.soak:main',
        ],
    },
)
