"""The ``acvsdps`` command line: parse, validate, delegate.  Each command builds a spec and calls one function.

The commands live in their modules, each adding itself to :data:`app` (``register(app)``): ``train``
(:mod:`.train`), ``sweep`` (:mod:`.sweep`), ``bench`` (:mod:`.bench`), ``plot`` and ``report``
(:mod:`.analysis`); what ``train`` and ``sweep`` share is in :mod:`.common` (the algorithms' shortcut options,
``--preset``, failed writes), ``--set`` in :mod:`.settings` and ``--config`` in :mod:`.files`.  This module
holds the app and the entry point (:func:`main`: every user error one line and exit code 2)."""

from __future__ import annotations

import errno
import sys

import typer

from acvsdps.cli import analysis, bench, sweep, train
from acvsdps.cli.common import WRITE_ERRNOS, write_error
from acvsdps.cli.settings import naming_set, parse_set, set_items, setting_values  # noqa: F401  (acvsdps.cli's names)
from acvsdps.core.errors import ConfigError

app = typer.Typer(
    name="acvsdps",
    help="Sample-complexity benchmark: DDPG vs CMA-ES on continuous mountain car (de Froissard de Broissia & Sigaud, 2016).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


@app.callback()
def _root() -> None:
    """acvsdps: how many interactions with the environment does a learner need?"""


for _commands in (train, sweep, bench, analysis):  # in this order in --help: train, sweep, bench, plot, report
    _commands.register(app)


def main(argv: list[str] | None = None) -> int:
    """Entry point: every user error is one line on stderr and a non-zero exit."""
    cmd = typer.main.get_command(app)
    try:
        # click's own main() would turn a KeyboardInterrupt into a bare exit code 130 (and SIGTERM's
        # checkpoint-and-stop into a SIGINT): make the context and invoke it here instead
        with cmd.make_context("acvsdps", list(sys.argv[1:] if argv is None else argv)) as ctx:
            rc = cmd.invoke(ctx)
    except ConfigError as e:
        print(f"acvsdps: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a full disk or a read-only output met while writing (commands map it first where they can)
        if e.errno not in WRITE_ERRNOS:
            raise
        verb = "access" if e.errno in (errno.EACCES, errno.EPERM) else "write"  # a permission error may be a read
        print(f"acvsdps: error: {write_error(e, verb=verb)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        return _interrupted(e)
    except Exception as e:  # click's exceptions (typer vendors click, so match them by shape)
        name = type(e).__name__
        if name == "Exit":
            return int(getattr(e, "exit_code", 0) or 0)
        if name == "Abort":
            print("acvsdps: aborted", file=sys.stderr)
            return 130
        if hasattr(e, "format_message") and hasattr(e, "exit_code"):
            if name == "NoArgsIsHelpError":
                print(e.format_message(), file=sys.stderr)
                return 2
            print(f"acvsdps: error: {' '.join(e.format_message().split())}", file=sys.stderr)
            return int(e.exit_code or 2)
        raise
    return rc if isinstance(rc, int) else 0


def _interrupted(e: KeyboardInterrupt) -> int:
    """Exit code 128 + the signal (130 for SIGINT, 143 for SIGTERM), with one line on what was kept."""
    signum = getattr(e, "signum", None)
    if signum is not None:  # acvsdps.run.runner.Interrupted: every unfinished run was checkpointed first
        import signal

        print(f"acvsdps: stopped by {signal.Signals(signum).name}; unfinished runs were checkpointed: the same command resumes them", file=sys.stderr)
        return 128 + signum
    print("acvsdps: interrupted; complete runs are kept, unfinished ones go on from their last checkpoint when the same command is run again", file=sys.stderr)
    return 130


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
