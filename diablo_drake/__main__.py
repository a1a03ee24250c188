"""``python -m diablo_drake`` and the ``diablo-drake`` command's entry point: the CLI, with a
Ctrl-C at any moment, even while the CLI itself or Drake is imported, one line and exit 130
(the shell's code for SIGINT)."""

import sys

from diablo_drake.interrupts import remember_sigint, sigint_arrived


def main() -> int:
    try:
        remember_sigint()
        from diablo_drake.cli import main as cli_main

        return cli_main()
    except (KeyboardInterrupt, ImportError):
        if not sigint_arrived():  # an ImportError of its own is a bug
            raise
        print("diablo-drake: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
