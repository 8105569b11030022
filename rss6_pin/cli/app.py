"""The ``rss6`` parser and :func:`main`: one subcommand per entry of :data:`COMMANDS`, errors as one line.

Exit codes: 0 success (also when the reader of stdout goes away, as ``rss6 fk ... | head`` does: the command
ends quietly); 1 a file could not be read or written; 2 a usage error, or any
:class:`~rss6_pin.errors.Rss6Error` (unreachable or singular pose, bad design file...),
printed as one line ``rss6: error: <message>`` on stderr (or a JSON object with ``--json``), never a
traceback; 130 interrupted (SIGINT, or SIGTERM while a job's pool runs).  With ``--json`` a command prints
one JSON object on stdout, its summary record, and nothing else.

Adding a subcommand
-------------------
Write ``add_<name>_command(subparsers, common)`` in the module of its family: it calls
:func:`~rss6_pin.cli.arguments.new_command` (which gives the subcommand the shared ``--design``/``--payload``
options) and sets ``func`` to a function ``(args, design) -> int`` returning the exit code.  Append it to
:data:`COMMANDS`.  Import heavy modules inside ``func``, not at the top of a command module, so that
``rss6 --help`` stays fast.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import re
import select
import sys
from collections.abc import Callable, Iterator, Sequence

from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError, OutputError, Rss6Error
from rss6_pin.files import check_output_folder

from .arguments import EXIT_ERROR, EXIT_IO_ERROR, EXIT_OK, PROG, Parser, UsageError, common_options
from .geometry import add_fk_command, add_ik_command, add_jacobian_command
from .jobs import add_loads_command, add_model_error_command, add_reproduce_command, add_retune_command
from .sweeps import add_design_sweep_command, add_singularity_command, add_workspace_command
from .view import add_export_mjcf_command, add_urdf_command, add_view_command

__all__ = ["COMMANDS", "EXIT_ERROR", "EXIT_IO_ERROR", "EXIT_OK", "get_argument_parser", "main"]


#: The subcommands, in the order ``rss6 --help`` lists them.  To add one, write
#: ``add_<name>_command(subparsers, common)`` in the module of its family and append it here.
COMMANDS: tuple[Callable[[argparse._SubParsersAction, argparse.ArgumentParser], None], ...] = (
    add_ik_command,
    add_fk_command,
    add_jacobian_command,
    add_urdf_command,
    add_view_command,
    add_model_error_command,
    add_reproduce_command,
    add_retune_command,
    add_loads_command,
    add_export_mjcf_command,
    add_workspace_command,
    add_singularity_command,
    add_design_sweep_command,
)


def get_argument_parser() -> argparse.ArgumentParser:
    """The ``rss6`` argument parser, with one subparser per entry of :data:`COMMANDS`."""
    parser = Parser(
        prog=PROG,
        description="Kinematics, Jacobians and models of the 6-RSS parallel manipulator.\n"
        "Command-line lengths are mm and angles degrees; --json output is SI plus degrees.",
        epilog="Run 'rss6 COMMAND --help' for the options of a command.\n"
        "Exit codes: 0 success, 1 file error, 2 usage error or rss6 error (unreachable pose...).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    subparsers = parser.add_subparsers(title="commands", dest="command", metavar="COMMAND")
    subparsers.required = True
    common = common_options()
    for add_command in COMMANDS:
        add_command(subparsers, common)
    for each in (parser, *subparsers.choices.values()):
        each._negative_number_matcher = _NEGATIVE_NUMBER  # "-1e-3" is a number, not an option
    return parser


#: What argparse must read as a negative number rather than an option: decimal and scientific forms.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rss6`` with ``argv`` (default ``sys.argv[1:]``) and return the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    as_json = "--json" in argv
    parser = get_argument_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help or --version printed what was asked
        return _exit_code(exc.code)
    except UsageError as exc:
        if not as_json:
            exc.parser.print_usage(sys.stderr)
        record = {"error": "UsageError", "field": "arguments", "value": argv, "rule": exc.message}
        return _fail(f"{exc.parser.prog}: {exc.message}" if as_json else exc.message, EXIT_ERROR, record, as_json)
    try:
        with _json_only(args):
            if args.payload_kg is not None and args.payload_refused:
                raise InvalidInputError("--payload", args.payload_kg, args.payload_refused)
            design = _load_design(args)
            if args.compiles:  # a job: its folder is checked first, so that a refusal is all it prints
                from .compilation import announce_compilation

                check_output_folder(args.out, args.command_name)
                announce_compilation()
            code = int(args.func(args, design) or EXIT_OK)
        sys.stdout.flush()  # here, so that a reader gone away is a BrokenPipeError caught below, not at exit
        return code
    except BrokenPipeError as exc:
        return _quiet_broken_pipe() if _stdout_gone() else _file_error(exc, as_json)
    except OutputError as exc:
        return _fail(str(exc), EXIT_IO_ERROR, exc.to_dict(), as_json)
    except Rss6Error as exc:
        return _fail(str(exc), EXIT_ERROR, exc.to_dict(), as_json)
    except OSError as exc:
        return _file_error(exc, as_json)
    except KeyboardInterrupt:
        return _fail("interrupted", 130, {"error": "KeyboardInterrupt", "field": "", "value": None, "rule": ""},
                     as_json)


@contextlib.contextmanager
def _json_only(args: argparse.Namespace) -> Iterator[None]:
    """With ``--json``, keep stdout for the one JSON object: whatever else a command prints goes to stderr."""
    args.json_out = sys.stdout
    if not args.json:
        yield
        return
    with contextlib.redirect_stdout(sys.stderr):
        yield


def _file_error(exc: OSError, as_json: bool) -> int:
    message = f"{exc.strerror or exc}: {exc.filename}" if exc.filename else str(exc)
    record = {"error": type(exc).__name__, "field": "file", "value": str(exc.filename), "rule": "must be "
              "readable and writable"}
    return _fail(message, EXIT_IO_ERROR, record, as_json)


def _stdout_gone() -> bool:
    """Whether the broken pipe is stdout's: its reader has closed it (a pipe with an error or hang-up pending)."""
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(events & (select.POLLERR | select.POLLHUP) for _, events in poller.poll(0))
    except (OSError, ValueError, AttributeError):  # not a file descriptor, or no poll on this system
        return False


def _quiet_broken_pipe() -> int:
    """The reader of stdout has gone (``rss6 fk ... | head``): end quietly, with no flush error at exit."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout is not a file descriptor (captured)
        pass
    return EXIT_OK


def _exit_code(code: object) -> int:
    if code is None:
        return EXIT_OK
    return code if isinstance(code, int) else EXIT_ERROR


def _fail(message: str, code: int, record: dict, as_json: bool) -> int:
    """Print the error as one line ``rss6: error: ...`` (or as one JSON object) on stderr; return ``code``."""
    if as_json:
        print(json.dumps({**record, "message": message, "exit_code": code}, allow_nan=False, ensure_ascii=False),
              file=sys.stderr)
    else:
        print(f"{PROG}: error: {message}", file=sys.stderr)
    return code


def _load_design(args: argparse.Namespace) -> Design:
    design = Design.paper() if args.design_file is None else Design.from_toml(args.design_file)
    if args.payload_kg is not None:
        design = dataclasses.replace(design, payload_mass=args.payload_kg)
    return design
