"""The ``rubble`` command line.

Subcommands are thin: each hands its arguments to the engine module that does the work.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from engine import __version__


def _verify(argv: Sequence[str]) -> int:
    from engine import verify

    return verify.main(argv)


def _build_native(argv: Sequence[str]) -> int:
    from engine import native

    parser = argparse.ArgumentParser(
        prog="rubble build-native", description="Build the native driver with CMake."
    )
    parser.parse_args(argv)
    print(native.build())
    return 0


COMMANDS: dict[str, tuple[Callable[[Sequence[str]], int], str]] = {
    "verify": (_verify, "run the verification cases of the bond and contact models"),
    "build-native": (_build_native, "build the native LIGGGHTS driver"),
}


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(f"usage: rubble COMMAND [ARGS]   (rubble {__version__})\n\ncommands:")
        for name, (_, text) in COMMANDS.items():
            print(f"  {name:14s} {text}")
        return 0 if args else 2
    if args[0] == "--version":
        print(f"rubble {__version__}")
        return 0
    command = COMMANDS.get(args[0])
    if command is None:
        print(f"rubble: unknown command {args[0]!r}; try rubble --help", file=sys.stderr)
        return 2
    return command[0](args[1:])


if __name__ == "__main__":
    sys.exit(main())
