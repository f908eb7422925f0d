"""Command-line entry point ``ipt_nav`` with one sub-command per tool module.

Each tool module exposes ``add_parser(subparsers)``, which registers its
sub-command(s) and sets ``func`` on the parser to a callable taking the parsed
arguments and returning the exit code.
"""

import argparse
import importlib
import os
import sys
from typing import List, Optional

from ipt_nav.progress import print_error

# Tool modules, imported only when the command line is parsed.
TOOL_MODULES = (
    'ipt_nav.params',
    'ipt_nav.replay',
    'ipt_nav.player',
    'ipt_nav.dmap',
    'ipt_nav.evaluate',
    'ipt_nav.bench',
    'ipt_nav.sim.cli',
)


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every tool's sub-commands."""
    parser = argparse.ArgumentParser(
        prog='ipt_nav', description='Visual navigation by inverse perspective transformation.')
    subparsers = parser.add_subparsers(dest='command', required=True)
    for name in TOOL_MODULES:
        importlib.import_module(name).add_parser(subparsers)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    """Run the sub-command named in ``argv`` (default ``sys.argv[1:]``).

    A reader that stops early (``ipt_nav eval ... | head``) ends the command
    quietly with exit code 1, as other command-line tools do; Ctrl-C ends it
    with ``ipt_nav COMMAND: interrupted`` and exit code 130; output that cannot be
    written (stdout on a full disk) with one error line and exit code 2.
    """
    args = build_parser().parse_args(argv)
    try:
        code = args.func(args)
        sys.stdout.flush()      # a failing write of the last lines shows here, not at exit
        return code
    except KeyboardInterrupt:
        # After a progress line of its own; what a command wrote so far is as it documents.
        print(f'\nipt_nav {args.command}: interrupted', file=sys.stderr)
        return 130
    except BrokenPipeError:
        _drop_stdout()
        return 1
    except OSError as exc:      # the tools report their own files' errors
        _drop_stdout()
        print_error(f'ipt_nav {args.command}', exc)
        return 2


def _drop_stdout() -> None:
    """Point stdout at /dev/null: nothing more can be written, nor the interpreter's flush."""
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


if __name__ == '__main__':
    sys.exit(main())
