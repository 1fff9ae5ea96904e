"""``quadlab campaign`` and ``campaign-report``: many flights over the axes of a
campaign file, on a local Dask cluster or an existing one."""

from __future__ import annotations

import sys

from quadlab.cli._common import EXIT_INTERRUPTED, UsageError, message_of, say


def register(sub) -> None:
    c = sub.add_parser("campaign", help="fly the Cartesian product of a campaign file's axes on Dask")
    c.add_argument("spec", metavar="SPEC.yaml")
    c.add_argument("--out", required=True, metavar="DIR", help="folder of the results (must be new or empty)")
    where = c.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N", help="LocalCluster worker processes (default: the cores)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://HOST:8786")
    c.add_argument("--resume", action="store_true", help="continue the campaign in DIR, flying the missing rows")
    c.add_argument("--limit", type=int, metavar="K", help="fly only the first K flights of the expansion")
    c.add_argument("--dry-run", action="store_true", help="print the expansion and the count; fly nothing")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.set_defaults(func=cmd_campaign)

    r = sub.add_parser("campaign-report", help="redraw a campaign's summary and figures from its dataset")
    r.add_argument("dir", metavar="DIR")
    r.set_defaults(func=cmd_campaign_report)


def cmd_campaign(args) -> int:
    from quadlab.campaign import CampaignError

    try:
        return _campaign(args)
    except CampaignError as exc:  # the library names its parameters; the command its options
        raise UsageError(message_of(exc)) from None


def _campaign(args) -> int:
    from pathlib import Path

    from quadlab.campaign import CampaignInterrupted, load_spec, run_campaign
    from quadlab.campaign.engine import prepare
    from quadlab.campaign.report import write_report

    if args.limit is not None and args.limit < 0:
        raise UsageError(f"--limit must be >= 0, got {args.limit}")
    spec = load_spec(args.spec)
    if args.dry_run:
        prepared = prepare(spec, Path(args.out))
        shown = 0
        for r in prepared.iter_rows(args.limit):  # streamed: a large campaign is never held in memory
            say(" ".join(f"{k}={r[k]}" for k in r))
            shown += 1
        say(f"{spec.name}: {spec.count()} flights" + (f", {shown} with --limit {args.limit}" if args.limit is not None else ""))
        return 0

    def announce(result):
        limited = f" (the first {result.total} with --limit)" if args.limit is not None else ""
        done = f", {result.skipped} already in {args.out}" if result.skipped else ""
        say(f"{spec.name}: {spec.count()} flights{limited}{done}; {result.total - result.skipped} to fly")
        sys.stdout.flush()

    try:
        result = run_campaign(args.spec, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                              limit=args.limit, progress=not args.no_progress, announce=announce)
    except CampaignInterrupted as exc:
        say(f"quadlab: {exc}; in {args.out}; run it again with --resume to fly the rest", file=sys.stderr)
        return EXIT_INTERRUPTED
    report = write_report(args.out, spec.name)
    say(report["summary"])
    unsuccessful = result.failed + result.errors
    say(f"{result.done} flown now, {unsuccessful} not successful ({result.failed} failed, {result.errors} errors)"
          + (f", {result.skipped} from before" if result.skipped else "")
          + (f"; {result.rate:.2f} flights/s on {result.workers} workers" if result.done else ""))
    say(f"results in {args.out}: flights.parquet, summary.md, " + ", ".join(p.name for p in report["files"][1:]))
    return 0


def cmd_campaign_report(args) -> int:
    from pathlib import Path

    from quadlab.campaign import CampaignError
    from quadlab.campaign.folder import check_part
    from quadlab.campaign.report import write_report

    out = Path(args.dir)
    if not (out / "flights.parquet").exists() and not (out / "flights.parquet").is_symlink():
        raise UsageError(f"{out}: not a campaign folder (no flights.parquet)")
    try:
        check_part(out / "flights.parquet")
        report = write_report(out)
    except CampaignError as exc:
        raise UsageError(message_of(exc)) from None
    say(report["summary"])
    say(f"written in {out}: " + ", ".join(p.name for p in report["files"]))
    return 0
