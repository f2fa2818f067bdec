# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
The bag tool (tmrp_bag): offline registration of recorded data, and replay for installs without ``ros2 bag``.

- ``tmrp_bag info IN``: topics, types, counts, duration, and which topics look like depth + camera_info pairs.
- ``tmrp_bag register IN OUT``: reads a ROS 2 bag (sqlite3 ``.db3`` or ``.mcap``) or a ROS 1 ``.bag`` with rosbags,
  registers every depth frame (and the configured channels) with the bag's camera_infos (or camera_calibration
  YAML files), and writes a ROS 2 bag with the registered topics and camera_info, stamped as the node stamps them.
  Same parameters as the node, from the same YAML file (``--params-file``, ``-p name:=value``).
- ``tmrp_bag play IN``: publishes a bag into the live graph at the recorded rate, with ``/clock``, preserving each
  topic's recorded QoS where the bag stores it (needs rclpy).

Nothing is lost silently: every depth frame is registered or counted with its reason; a message that cannot be
decoded is reported with its topic and time and skipped. Writing goes to a temporary folder beside OUT that is
renamed into place at the end, so an interrupted run leaves no half-written bag under the output name.

Modules: :mod:`.reader` (opening bags, errors, ``info``), :mod:`.register` (offline registration), :mod:`.play`
(replay into the live graph), :mod:`.messages` (ROS messages as rosbags builds them), :mod:`.cli` (the command line).
"""

from __future__ import annotations

from tmrp_ros.bag.cli import main
from tmrp_ros.bag.play import play
from tmrp_ros.bag.reader import BagError, UsageError
from tmrp_ros.bag.register import Summary, register_bag
from tmrp_ros.bag.topics import info

__all__ = ['BagError', 'Summary', 'UsageError', 'info', 'main', 'play', 'register_bag']
