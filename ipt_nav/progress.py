"""Progress and error lines on stderr for the command-line tools, and stopping their children."""

import signal
import subprocess
import sys
import time
from typing import Optional, TextIO


def one_line(message) -> str:
    """Return ``str(message)`` with every run of whitespace, newlines included, as one space."""
    return ' '.join(str(message).split())


def print_error(prog: str, message, lead: str = '') -> None:
    """Print ``PROG: error: MESSAGE`` on stderr, on one line (after ``lead``)."""
    print(f'{lead}{prog}: error: {one_line(message)}', file=sys.stderr)


def stop_process(proc: subprocess.Popen, sig: int = signal.SIGTERM,
                 timeout_s: float = 10.0) -> int:
    """Send ``sig`` to ``proc`` unless it has exited, kill it after ``timeout_s``.

    Returns:
        its exit code (negative: the signal that ended it).
    """
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


class ProgressLine:
    """One progress line: rewritten in place on a terminal, on a line of its own otherwise.

    On a terminal at most every 0.2 s; otherwise (a log file or a pipe) at every tenth of
    ``total``.

    Args:
        total: the amount of work in the units of ``done`` (images, seconds).
        stream: where to write (stderr); None writes nothing.
    """

    def __init__(self, total: float, stream: Optional[TextIO]):
        self.total = total if total > 0 else 1.0
        self.stream = stream
        self.tty = stream is not None and stream.isatty()
        self._last_time = -float('inf')
        self._last_decile = 0
        self._last_line = ''

    def update(self, done: float, line: str, final: bool = False) -> None:
        """Show ``line`` (throttled) for ``done`` of the total; ``final`` ends it."""
        if self.stream is None:
            return
        if self.tty:
            now = time.monotonic()
            if final or now - self._last_time >= 0.2:
                self._last_time = now
                self.stream.write('\r' + line + ('\n' if final else ''))
                self.stream.flush()
            return
        decile = int(10 * done // self.total)
        if (final or decile > self._last_decile) and line != self._last_line:
            self._last_decile = decile
            self._last_line = line
            self.stream.write(line + '\n')
            self.stream.flush()
