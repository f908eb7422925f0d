"""Checks shared by the command-line tests."""


def one_error_line(err: str, tool: str) -> str:
    """Return the only line of stderr ``err``, checked to be ``ipt_nav TOOL: error: ...``."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f'ipt_nav {tool}: error: '), err
    return lines[0]
