"""Shared test set-up: DDS isolation for every test process and its children."""

import atexit
import os
import shutil
import tempfile

# Every process touching DDS in these tests stays on localhost and on a domain
# of its own (two per pid: N and N + 1, within 2-59: ROS's safe range, below the
# simulator's 60-99 and clear of the default 0), so concurrent test runs never
# hear each other. Set before any rclpy.init.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(2 + 2 * (os.getpid() % 29))
os.environ.pop('ROS_LOCALHOST_ONLY', None)
# ROS's own log files of the test processes go to a temporary directory, not ~/.ros/log.
os.environ['ROS_LOG_DIR'] = tempfile.mkdtemp(prefix='ipt_nav_test_ros_log_')
atexit.register(shutil.rmtree, os.environ['ROS_LOG_DIR'], True)
