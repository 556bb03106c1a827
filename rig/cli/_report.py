"""``rig report``: a thin layer over :func:`rig.report.write_report`."""

from __future__ import annotations

from rig.report import write_report

from ._common import path_arg, refuse_dataset_outputs

__all__ = ["cmd_report", "add_commands"]


def cmd_report(args) -> int:
    refuse_dataset_outputs(args.out)
    path, report = write_report(args.dir, args.occlusion, args.out)
    print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB): {report.summary}")
    return 0


def add_commands(sub) -> None:
    """Register ``rig report`` on the CLI's subparsers."""
    p = sub.add_parser(
        "report",
        help="a static HTML page of a sweep or a scored dataset (DIR/report.html)",
        description="One self-contained HTML page (images inlined, no external resources) of a "
        "rig sweep output folder or of a dataset folder after rig estimate (or rig validate) "
        "and rig score: summary, error tables and plots per method, pitch error, "
        "timings per stage, failures by reason, occlusion and provenance.",
    )
    p.add_argument("dir", type=path_arg, help="sweep output folder or scored dataset folder")
    p.add_argument(
        "--occlusion",
        type=path_arg,
        default=None,
        metavar="PATH",
        help="rig occlusion --json output (or a folder holding it) to show; default DIR/occlusion/",
    )
    p.add_argument("--out", type=path_arg, default=None, help="write the page here (default DIR/report.html)")
    p.set_defaults(func=cmd_report)
