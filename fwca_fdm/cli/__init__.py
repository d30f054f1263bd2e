"""The ``fwca`` command line: argument parsing only; one module per command group."""
import sys

try:
    from fwca_fdm.cli.main import build_parser, main
except KeyboardInterrupt:
    # Ctrl-C while the command line's modules load (numpy, pyarrow, JSBSim: up to a second),
    # before main() can catch it: the same line and status as an interrupted command
    sys.stderr.write("fwca: interrupted\n")
    raise SystemExit(130) from None

__all__ = ["build_parser", "main"]
