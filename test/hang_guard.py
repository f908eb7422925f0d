"""A pytest plugin that turns a hanging test into a failed run.

When one test (its set-up, call and tear-down together) runs longer than
``IPT_NAV_TEST_HANG_S`` seconds (default :data:`HANG_S`), every thread's
traceback goes to the terminal's stderr and the process exits with code 1:
a test that never returns (a ``main`` spinning for ever) fails CI instead of
holding it until its time limit. conftest.py imports both hooks.
"""

import faulthandler
import os

import pytest

HANG_S = 300.0      # the slowest test takes about 16 s here, its module's set-up included
_stderr_fd = None


def pytest_configure(config):
    """Keep a copy of the terminal's stderr: output capture replaces fd 2 during tests."""
    global _stderr_fd
    _stderr_fd = os.dup(2)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Arm the exit timer for one test's set-up, call and tear-down."""
    timeout_s = float(os.environ.get('IPT_NAV_TEST_HANG_S', HANG_S))
    faulthandler.dump_traceback_later(timeout_s, exit=True, file=_stderr_fd)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
