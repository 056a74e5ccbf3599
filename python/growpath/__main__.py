"""``python -m growpath`` and the ``growpath`` command: the entry point, the only importer of
growpath.cli.

``growpath --version`` and ``growpath --help`` are answered here, without importing growpath.cli
(which imports numpy, the native core and the planner: about 0.5 s): the version from
growpath._version, the help from a parser with the same top level as the command's
(growpath.commands holds its texts for both; tests/test_cli_startup.py checks that both print
the same). Everything else
goes to growpath.cli.
"""

import sys

from growpath.commands import COMMANDS, DESCRIPTION, EPILOG


def top_level_parser():
    """A parser with growpath.cli's top level (no command options): what ``--help`` prints."""
    import argparse

    from growpath._version import __version__

    parser = argparse.ArgumentParser(prog="growpath", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    for name, text in COMMANDS:
        commands.add_parser(name, help=text)
    return parser


def main(argv: list[str] | None = None) -> int:
    """The ``growpath`` command: its exit status."""
    args = sys.argv[1:] if argv is None else list(argv)
    if args in (["--version"], ["--help"], ["-h"]):
        top_level_parser().parse_args(args)  # prints, and exits with status 0
    from growpath.cli import main as command

    return command(argv)


if __name__ == "__main__":
    sys.exit(main())
