"""`survey`: the command line. Parses arguments, sets up logging, calls the library.

Exit status: 0 success; 2 a user error (one line on stderr naming the file or
option); 1 an internal failure.
"""

from __future__ import annotations

import argparse
import logging
import sys

EXIT_OK, EXIT_INTERNAL, EXIT_USER, EXIT_NO_MAP = 0, 1, 2, 3


class UserError(Exception):
    pass


def cmd_sitl(args, rest: list[str]) -> int:
    from sitl.__main__ import main as sitl_main

    return sitl_main(rest)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="survey",
        description="Drone survey of row crops: from a point cloud to a map of every plant.",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log each stage")
    sub = p.add_subparsers(dest="command", required=True)

    from mission import (
        cli_batch,
        cli_evaluate,
        cli_flight,
        cli_locate,
        cli_merge,
        cli_process,
        cli_season,
    )

    # each subcommand's parser and command live in its own module (set_defaults(run=))
    cli_locate.add_parser(sub)
    cli_evaluate.add_parser(sub)
    cli_merge.add_parser(sub)
    cli_flight.add_parsers(sub)
    cli_process.add_parser(sub)
    cli_batch.add_parser(sub)
    cli_season.add_parser(sub)
    sub.add_parser(
        "sitl",
        help="the simulator (python -m sitl): the vehicle; `sitl field`: simulated fields",
        add_help=False,
    )
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    if argv and argv[0] == "sitl":
        args, rest = parser.parse_args(["sitl"]), argv[1:]
    else:
        args, rest = parser.parse_args(argv), []
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    from mission.plot import PlotError
    from processing.errors import NoMapError, ProcessingError

    try:
        if args.command == "sitl":
            return cmd_sitl(args, rest)
        return args.run(args, UserError)
    except NoMapError as exc:  # the data were good, the survey cannot give a map
        print(f"survey: no map: {exc}", file=sys.stderr)
        return EXIT_NO_MAP
    except (UserError, ProcessingError, PlotError) as exc:
        print(f"survey: error: {exc}", file=sys.stderr)
        return EXIT_USER
    except KeyboardInterrupt:
        print("survey: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal failure: one line, details with -v
        logging.getLogger("mission").debug("internal error", exc_info=True)
        print(
            f"survey: internal error: {type(exc).__name__}: {exc} (run with -v for details)",
            file=sys.stderr,
        )
        if args.verbose:
            import traceback

            traceback.print_exc()
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
