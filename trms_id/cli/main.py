"""Command line: argument parsing and exit codes only; the work is done in ``pipeline``."""

from __future__ import annotations

import argparse
import contextlib
import logging
import signal
import sys
from typing import Iterator, Sequence

from ..errors import Terminated, TrmsIdError

EXIT_OK, EXIT_SOLVER_FAILED, EXIT_USAGE = 0, 1, 2
EXIT_SIGINT, EXIT_SIGTERM = 130, 143  # 128 + signal number, as a shell reports a signalled process

# Commands implemented outside trms_id.cli.commands (one module per larger feature).
_COMMAND_MODULES = {"fit-many": "fleet", "discover": "discover", "import": "data"}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="trms-id", description="Grey-box identification of physical models "
                                "(TRMS, MEMS gyroscopes, user models) with CasADi multiple shooting and IPOPT.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    m = sub.add_parser("models", help="list every model with its signals, parameters, term slots and roles")
    m.add_argument("name", nargs="?", help="show one model only: a registry name or a user model file (FILE.py)")
    m.add_argument("--term", action="append", default=[], metavar="SLOT=KIND",
                   help="build with this term in a slot (repeatable; KIND may be 'off') and list the "
                        "parameters the choice brings")
    m.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="a model option (repeatable; VALUE read as YAML, e.g. n_tanks=3)")
    m.add_argument("--effects", action="store_true",
                   help="also list the candidate effects trms-id discover may try on the model (its library)")
    m.add_argument("--json", action="store_true", help="machine-readable output")

    s = sub.add_parser("simulate", help="simulate a model from a simulation config and write a canonical dataset")
    s.add_argument("config")
    s.add_argument("--out", required=True, help="output folder for <name>.csv and <name>.yaml")

    f = sub.add_parser("fit", help="fit a model to data as a config describes; writes a run folder")
    f.add_argument("config")
    f.add_argument("--out", help="run folder (default: report.folder, else ./runs/<name>); never overwritten")
    f.add_argument("--quiet", action="store_true", help="no live progress")

    c = sub.add_parser("compare", help="evaluate fitted runs on the same data; writes a Table-4-style comparison")
    c.add_argument("runs", nargs="+", help="run folders written by 'trms-id fit'")
    c.add_argument("--data", nargs="*", help="dataset files to evaluate on: canonical datasets or raw recordings "
                   "(CSV/MAT, imported as 'trms-id import' would; default: each run's validation and test data, "
                   "else its training data)")
    c.add_argument("--import-spec", metavar="FILE.yaml", help="import spec for the raw --data files (the keys of "
                   "a config entry's 'import:'; default: detect everything)")
    c.add_argument("--out", help="folder for comparison.md/.csv/.tex (default: ./runs/compare)")
    c.add_argument("--labels", "--label", nargs="*", help="column labels, one per run (default: each run's "
                   "config name; runs sharing one are told apart by their folder names)")

    r = sub.add_parser("regress", help="refit reference configs and compare identified parameters with golden JSON")
    r.add_argument("configs", nargs="*", help="fit configs (default: every golden file's recorded config)")
    r.add_argument("--golden", default="tests/golden", help="folder of golden files (default: tests/golden)")
    r.add_argument("--update", action="store_true", help="rewrite the golden files and show the diff")
    r.add_argument("--work", help="folder for the refit run folders (default: a temporary folder)")
    r.add_argument("--quiet", action="store_true", help="no live progress")

    fm = sub.add_parser("fit-many", help="fit a fleet of datasets (× multistart × bootstrap) on Dask; resumable")
    fm.add_argument("config", help="fit config; its data.train is replaced by each dataset in turn")
    fm.add_argument("--datasets", nargs="+", required=True, metavar="GLOB|LIST",
                    help="dataset files, globs or folders (a folder of datasets is one unit); comma-separated too")
    fm.add_argument("--multistart", type=int, help="starts per unit (default: estimation.multistart)")
    fm.add_argument("--bootstrap", type=int, default=0, help="bootstrap resamples per unit (default: 0)")
    fm.add_argument("--blocks", type=int, default=8, help="blocks per record for the block bootstrap (default: 8)")
    fm.add_argument("--seed", type=int, help="master seed of starts and resamples (default: estimation.seed)")
    fm.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://127.0.0.1:8786 "
                    "(default: start a local cluster)")
    fm.add_argument("--workers", type=int, help="local-cluster worker processes (default: one per core)")
    fm.add_argument("--out", help="output folder (default: ./runs/<name>-fleet); rerunning into it resumes")
    fm.add_argument("--max-tasks", type=int, help="run at most this many unfinished tasks now")
    fm.add_argument("--quiet", action="store_true", help="no progress counter")

    dc = sub.add_parser("discover", help="fit, test residuals, find a missing effect, refit; error before/after")
    dc.add_argument("config", help="fit config (needs train and validation data)")
    dc.add_argument("--out", help="run folder (default: ./runs/<name>-discover); never overwritten")
    # no argparse defaults: an option not given comes from the config's discovery section, else from
    # DiscoveryOptions; the literals in the help keep `trms-id --help` free of the CasADi import, and a test
    # holds them equal to DiscoveryOptions
    dc.add_argument("--max-additions", type=int,
                    help="at most this many accepted effects (default: discovery.max_additions, 2)")
    dc.add_argument("--top-k", type=int,
                    help="candidates refitted from each ranking per iteration (default: discovery.top_k, 5)")
    dc.add_argument("--library", nargs="*", help="effect names to consider (default: all that fit the model)")
    dc.add_argument("--workers", type=int, help="processes refitting candidates in parallel (default 2; 1 = none)")
    dc.add_argument("--previous", nargs="*", default=[], metavar="EFFECT",
                    help="effects an earlier discover run found: added to the config's model and re-tested "
                         "after every new acceptance (dropped when no longer significant); each a name "
                         "(T1h), a name with its shape (T1h:width=0.01), or the earlier run's folder, whose "
                         "accepted effects keep the shapes they were accepted at")
    dc.add_argument("--quiet", action="store_true", help="no live progress")

    from .data import add_import_parser

    add_import_parser(sub)

    d = sub.add_parser("datasets", help="list the measured-data manifest, or fetch a dataset")
    d.add_argument("action", nargs="?", choices=["list", "fetch"], default="list")
    d.add_argument("name", nargs="?")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command is None:
        _parser().print_help()
        return EXIT_USAGE
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    import importlib

    # Command modules are imported late so that `trms-id --help` stays fast.
    module = importlib.import_module(f"trms_id.cli.{_COMMAND_MODULES.get(args.command, 'commands')}")
    try:
        with _sigterm_raises():
            return getattr(module, f"cmd_{args.command.replace('-', '_')}")(args)
    except TrmsIdError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # output piped into e.g. `head`: not an error of ours
        sys.stderr.close()
        return EXIT_OK
    except Terminated:
        print("terminated", file=sys.stderr)
        return EXIT_SIGTERM
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_SIGINT
    except SystemError as exc:  # a signal inside a C extension's conversion (see interrupts.interrupt_behind)
        from .. import interrupts

        ended = interrupts.interrupt_behind(exc)
        if ended is None:
            raise
        print("terminated" if isinstance(ended, Terminated) else "interrupted", file=sys.stderr)
        return EXIT_SIGTERM if isinstance(ended, Terminated) else EXIT_SIGINT


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While a command runs, SIGTERM raises :class:`Terminated` in the main thread (as SIGINT raises
    KeyboardInterrupt), so run folders get their final status and clusters are shut down."""
    from .. import interrupts

    def on_term(signum, frame):  # noqa: ARG001 — the signal module's signature
        raise interrupts.record(Terminated())

    def on_int(signum, frame):  # noqa: ARG001
        raise interrupts.record(KeyboardInterrupt())

    try:
        previous = signal.signal(signal.SIGTERM, on_term)
        previous_int = signal.signal(signal.SIGINT, on_int)
    except ValueError:  # not the main thread (e.g. main() called from a worker thread): leave it alone
        yield
        return
    interrupts.clear()
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
        interrupts.clear()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
