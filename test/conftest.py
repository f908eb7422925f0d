"""Shared test set-up: DDS isolation for every test process and its children, and a hang guard."""

import atexit
import os
import shutil
import tempfile

from domains import claim_domain_pair
from hang_guard import pytest_configure, pytest_runtest_protocol  # noqa: F401 (hooks)

# Every process touching DDS in these tests stays on localhost and on a domain
# pair of its own (N and N + 1), so concurrent test runs never hear each other.
# Set before any rclpy.init.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
_first, _DOMAIN_LOCK = claim_domain_pair(os.getpid())
os.environ['ROS_DOMAIN_ID'] = str(_first)
os.environ.pop('ROS_LOCALHOST_ONLY', None)
# ROS's own log files of the test processes go to a temporary directory, not ~/.ros/log.
os.environ['ROS_LOG_DIR'] = tempfile.mkdtemp(prefix='ipt_nav_test_ros_log_')
atexit.register(shutil.rmtree, os.environ['ROS_LOG_DIR'], True)
