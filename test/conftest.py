"""Shared test set-up: DDS isolation for every test process and its children."""

import os

# Every process touching DDS in these tests stays on localhost and on a domain
# of its own (two per pid: N and N + 1), so concurrent test runs never hear
# each other. Set before any rclpy.init.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(120 + (2 * os.getpid()) % 100)
os.environ.pop('ROS_LOCALHOST_ONLY', None)
