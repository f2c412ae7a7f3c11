"""What ``trms-id fit-many`` prints; the fleet itself is planned and run by :mod:`trms_id.fleet`."""

from __future__ import annotations

import sys
from pathlib import Path

EXIT_OK, EXIT_SOLVER_FAILED, EXIT_USAGE, EXIT_PARTIAL = 0, 1, 2, 3
"""0: every task converged; 1: no unit converged; 2: every task stopped on a configuration or data error;
3: partial — some tasks failed, errored or were not run."""


class _Counter:
    """A finished-task counter on stderr, one line per task."""

    def __init__(self, stream=None) -> None:
        self._stream = stream or sys.stderr

    def __call__(self, p) -> None:
        width = len(str(p.total))
        msg = f"[{p.done:>{width}}/{p.total}] {p.task_id} {p.status}"
        if p.wall_time == p.wall_time:  # not NaN
            msg += f" ({p.wall_time:.1f} s)"
        if p.error:
            msg += f": {p.error.splitlines()[0][:160]}"
        if p.failed:
            msg += f"  [{p.failed} not converged so far]"
        print(msg, file=self._stream, flush=True)


FLEET_EXIT_CODES = {"converged": EXIT_OK, "failed": EXIT_SOLVER_FAILED, "error": EXIT_USAGE, "partial": EXIT_PARTIAL}


def fleet_exit_code(outcome) -> int:
    """0 every task converged, 3 partial (some failed, errored or pending), 1 nothing converged,
    2 nothing converged because every task stopped on a configuration or data error."""
    from ..fleet import fleet_status

    return FLEET_EXIT_CODES[fleet_status(outcome)[0]]


def cmd_fit_many(args) -> int:
    import logging

    from ..fleet import plan_fleet, run_fleet

    # Dask logs every connection at INFO; the counter says what matters. Nanny warnings are about
    # killing slow-to-exit workers at shutdown; lost workers show up as task errors. Importing
    # distributed first: its import sets its own logger levels.
    try:
        import distributed  # noqa: F401
    except ImportError:
        pass  # run_fleet reports the missing dependency when it needs a cluster
    logging.getLogger("distributed").setLevel(logging.WARNING)
    logging.getLogger("distributed.nanny").setLevel(logging.ERROR)

    plan = plan_fleet(args.config, args.datasets, multistart=args.multistart, bootstrap=args.bootstrap,
                      blocks=args.blocks, seed=args.seed)
    out = Path(args.out) if args.out else Path.cwd() / "runs" / f"{plan.config.name}-fleet"
    where = f"scheduler {args.scheduler}" if args.scheduler else (
        f"a local cluster of {args.workers} worker(s)" if args.workers else "a local cluster (one worker per core)")
    if not args.quiet:
        print(f"fit-many: {len(plan.units)} unit(s), {len(plan.tasks)} task(s) on {where}; results in {out}",
              file=sys.stderr, flush=True)
    outcome = run_fleet(plan, out, scheduler=args.scheduler, workers=args.workers, max_tasks=args.max_tasks,
                        progress=None if args.quiet else _Counter())
    c = outcome.summary["counts"]
    print(f"{plan.model_name}: {c['tasks']} tasks — ran {len(outcome.ran)} now, {len(outcome.skipped)} already "
          f"done; {c['converged']} converged, {c['failed']} solver failed, {c['error']} errors, "
          f"{c['pending']} not run")
    units = outcome.summary["units"]
    failed = [n for n, u in units.items() if not u["ok"]]
    if failed:
        print("failed units: " + "; ".join(f"{n} ({units[n]['error']})".splitlines()[0][:200] for n in failed))
    for p, f in outcome.summary["fleet"].items():
        if f.get("n"):
            out_txt = ", ".join(f["outliers"]) or "none"
            print(f"  {p:<12} median {f['median']:<12.6g} MAD {f['mad']:<10.3g} over {f['n']} units; "
                  f"outliers: {out_txt}")
    print(f"report: {outcome.folder / 'report.md'}")
    return fleet_exit_code(outcome)
