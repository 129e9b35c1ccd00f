"""``intrimorph batch``: many morphs from a manifest on Dask, resumable and fault tolerant."""

from __future__ import annotations

import sys
from argparse import Namespace
from pathlib import Path
from typing import Any

from .common import UsageError, nonnegative_int, positive_int, progress_display


def add_parser(commands: Any) -> None:
    batch = commands.add_parser(
        "batch", help="many morphs from a manifest on Dask: resumable, fault tolerant"
    )
    batch.add_argument("manifest", metavar="MANIFEST", help="jobs: .csv or .jsonl")
    batch.add_argument("-o", "--output", required=True, metavar="OUT")
    batch.add_argument(
        "--scheduler",
        default="local",
        metavar="local|ADDRESS",
        help="'local' (default): a cluster of worker processes on this machine; or the "
        "address of a running Dask scheduler (e.g. tcp://host:8786)",
    )
    batch.add_argument(
        "--workers", type=positive_int, default=None, metavar="N", help="local worker processes"
    )
    batch.add_argument(
        "--retries", type=nonnegative_int, default=2, metavar="K", help="extra attempts per job (2)"
    )
    batch.add_argument(
        "--shared-filesystem",
        action="store_true",
        help="the workers of --scheduler ADDRESS see the client's files: they read inputs "
        "and write outputs by path instead of receiving and sending bytes (always so on "
        "the local cluster)",
    )
    batch.add_argument("-q", "--quiet", action="store_true")
    batch.set_defaults(run=run)


def run(args: Namespace) -> int:
    from ..batching import batch, claim_batch_folder, job_inputs, read_manifest

    jobs = read_manifest(args.manifest)
    claim_batch_folder(Path(args.output), [args.manifest, *job_inputs(jobs)])
    client = None
    if args.scheduler != "local":
        try:
            from distributed import Client
        except ImportError as error:
            raise UsageError("batches run on Dask: pip install 'intrimorph[batch]'") from error
        try:
            client = Client(args.scheduler, timeout="10s")
        except OSError as error:
            raise UsageError(
                f"cannot reach the Dask scheduler {args.scheduler}: {error}"
            ) from error

    def dashboard(link: str) -> None:
        if not args.quiet:
            print(f"Dask dashboard: {link}", file=sys.stderr)

    try:
        with progress_display(args.quiet) as progress:
            summary = batch(
                jobs, args.output, client=client, workers=args.workers, retries=args.retries,
                shared_filesystem=args.shared_filesystem or client is None, progress=progress,
                on_dashboard=dashboard,
            )  # fmt: skip
    finally:
        if client is not None:
            client.close()
    counts = summary.status_counts()
    if not args.quiet:
        told = ", ".join(f"{n} {status}" for status, n in sorted(counts.items()))
        where = Path(args.output) / "batch.json"
        print(f"{len(summary.rows)} jobs ({told}) in {summary.seconds:.1f} s: {where}")
        for row in summary.rows:
            if row["status"] == "failed":
                print(f"  {row['name']}: {row.get('error')}", file=sys.stderr)
    return 1 if counts.get("failed") else 0
