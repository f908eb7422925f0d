"""DDS domains of the test processes: a free pair each, even for concurrent test runs."""

import fcntl
import os
import tempfile

DOMAIN_PAIRS = 29       # domains 2-59: ROS's safe range, below the simulator's 60-99, not 0


def claim_domain_pair(pid: int):
    """Return the first N of a free domain pair (N, N + 1) and the lock that holds it.

    Pairs are tried from the pid's own on; a pair is taken while its lock file in
    the temporary directory is locked, which ends with the process. With every
    pair held by another process, the pid's pair is returned without a lock.
    """
    for k in range(DOMAIN_PAIRS):
        first = 2 + 2 * ((pid + k) % DOMAIN_PAIRS)
        lock = open(os.path.join(tempfile.gettempdir(), f'ipt_nav_test_domain_{first}.lock'), 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return first, lock
        except OSError:
            lock.close()
    return 2 + 2 * (pid % DOMAIN_PAIRS), None
