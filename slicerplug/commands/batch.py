"""``slicerplug batch DIR|LIST.txt -o OUT``: decompose and cost every model of a catalog."""
from __future__ import annotations

import argparse
import sys

from ..app import add_pipeline_options
from ._common import add_profile_option, add_quiet_option


def register(sub) -> None:
    p = sub.add_parser("batch", help="decompose and cost every model of a folder or list (local pool or Dask)",
                       description="Run `decompose` and the cost model on every model of a folder (searched "
                                   "recursively) or a text list of paths. Writes OUT/<model>/ per model, "
                                   "OUT/catalog.csv (+ catalog.parquet with pyarrow) and OUT/index.html. "
                                   "Runs on a local process pool, or on a Dask cluster with --scheduler.")
    p.add_argument("source", metavar="DIR|LIST.txt", help="folder of models, or a text file with one path a line")
    p.add_argument("-o", "--out", required=True, help="output folder")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: CPU count)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on this Dask distributed scheduler instead of a local pool (see docs/batch.md)")
    p.add_argument("--resume", action="store_true", help="skip models already finished in OUT with the same options")
    p.add_argument("--retries", type=int, default=2, help="tries again for a task lost with its worker (default 2)")
    add_pipeline_options(p, exporting=False)  # each model as by `slicerplug decompose`
    p.add_argument("--no-picture", action="store_true", help="do not render decomposition.png per model")
    add_profile_option(p)
    add_quiet_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from costmodel.profiles import load_profile

    from ..app import options_from_args
    from ..batch import run_batch
    from ..progress import reporter

    profile = load_profile(args.profile, overrides=args.set)  # fails here, before any work, when bad
    # one process per model unless --jobs says otherwise: the batch itself runs models side by side
    options = options_from_args(args, profile=profile, picture=not args.no_picture, jobs=args.jobs or 1)
    report = run_batch(args.source, args.out, options=options, workers=args.workers, scheduler=args.scheduler,
                       resume=args.resume, retries=args.retries, progress=reporter(quiet=args.quiet))
    if not args.quiet:
        for r in report.rows:
            if r["status"] != "ok":
                print(f"  {r['model']}: {r['status']}: {r['error']}", file=sys.stderr)
        c = report.counts()
        first = f", first result after {report.first_result_s:.1f} s" if report.first_result_s is not None else ""
        print(f"{len(report.rows)} model(s): {c['ok']} ok, {c['failed']} failed, {c['skipped']} skipped; "
              f"{len(report.computed)} computed, {len(report.reused)} reused, {report.seconds:.1f} s{first}")
        print(f"  catalog: {args.out}/catalog.csv, summary page: {args.out}/index.html")
    return 0
