"""Pieces shared by the dataset and sweep pages: the page record, failure and provenance sections."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

from rig.core import json_text, software_versions
from rig.evaluate import REASONS

from ._html import definitions, esc, num, paragraph, section, table, text_cell

__all__ = ["Report", "reason_of", "reason_table", "failure_section", "provenance_section"]


@dataclass
class Report:
    """A page before it is written: title, header lines, sections (HTML) and a one-line summary."""

    title: str
    subtitle: list[str]
    sections: list[str]
    summary: str


def reason_of(record: dict) -> str:
    return record.get("reason") or record.get("error") or "unknown"


def reason_table(records: dict[str, list[dict]], key: str = "failures") -> str:
    """Records counted by reason per method: failed trials, or what was left out of the others.

    Parameters
    ----------
    records : method -> records, each with ``reason`` (a code of :data:`rig.evaluate.REASONS`) or,
        from a scorer that gives none, ``error``; ``message`` or ``error`` the details; and where it
        happened (``cell``, ``trial``, ``view``, ``pin``, whichever it has)
    key : the keys' family: ``KEY.METHOD.REASON`` is the count
    """

    rows = []
    for m, mine in records.items():
        for reason, count in Counter(reason_of(r) for r in mine).most_common():
            these = [r for r in mine if reason_of(r) == reason]
            # non-breaking spaces keep "cell 0 trial 3" on one line
            where = [
                "\u00a0".join(f"{k}\u00a0{r[k]}" for k in ("cell", "trial", "view", "pin") if k in r) for r in these
            ]
            message = next(
                (r.get("message") or r.get("error") for r in these if r.get("message") or r.get("error")), ""
            )
            message = "" if message == reason else message  # a scorer without codes: the error is the reason
            rows.append(
                [
                    text_cell(m),
                    text_cell(reason),
                    num(count, f"{key}.{m}.{reason}", 0),
                    text_cell(REASONS.get(reason, ""), wrap=True),
                    text_cell(message, wrap=True),
                    text_cell(
                        ", ".join(where[:12]) + (f" and {len(where) - 12} more" if len(where) > 12 else ""), wrap=True
                    ),
                ]
            )
    return table(["method", "reason", "count", "meaning", "first message", "where"], rows) if rows else ""


def failure_section(failed: dict[str, list[dict]], degraded: dict[str, list[dict]] | None = None) -> str:
    """Failed trials by reason, then what was left out of the trials that kept their estimate.

    Parameters
    ----------
    failed : dict
        Method -> failed trials' records, each with ``reason`` (a code of
        :data:`rig.evaluate.REASONS`) or ``error``, ``message``, and where it happened (``cell``,
        ``trial``); ``score.json``'s ``failed``.
    degraded : dict, optional
        Method -> the notes of trials that kept their estimate (``trial``, ``view`` or ``pin``,
        ``reason``, ``message``); ``score.json``'s ``degraded``.

    Returns
    -------
    str
        HTML: a table of counts by method and reason (each count a ``data-key`` cell,
        ``failures.METHOD.REASON`` and ``degraded.METHOD.REASON``), or "No failed trials.".

    Examples
    --------
    >>> from rig.report import failure_section
    >>> failed = {"map": [{"trial": 3, "reason": "pin_not_seen", "message": "pin P2 measured in 1 of 8 views"}]}
    >>> html = failure_section(failed)
    >>> '<td data-key="failures.map.pin_not_seen">1</td>' in html, "pin P2 measured in 1 of 8 views" in html
    (True, True)
    >>> "No failed trials." in failure_section({"map": []})
    True
    """
    parts = [
        reason_table(failed) or paragraph("No failed trials."),
        paragraph(
            "A failed trial has no estimate: it is counted here and left out of the error statistics.", note=True
        ),
    ]
    left_out = reason_table(degraded or {}, "degraded")
    if left_out:
        parts += ["<h3>Left out of trials that kept their estimate</h3>", left_out]
    return "\n".join(parts)


def _specs_details(specs: dict[str, dict]) -> str:
    """Collapsible full specs (JSON), one block per name."""
    return "\n".join(
        f"<details><summary>{esc(name)}</summary><pre>{esc(json_text(spec).rstrip())}</pre></details>"
        for name, spec in specs.items()
    )


def provenance_section(facts: list[tuple[str, str]], specs: dict[str, dict]) -> str:
    """The page's "Provenance" section: what was run and with what.

    Parameters
    ----------
    facts : (label, value) pairs of the run (seeds, settings, the software that ran it)
    specs : the full specs by name (component and rig as JSON), shown folded

    Returns
    -------
    str
        The section's HTML: the facts, this report's software versions, then the specs.
    """
    report_sw = ", ".join(f"{k} {v}" for k, v in software_versions().items())
    body = definitions([*facts, ("report written with", report_sw)]) + _specs_details(specs)
    return section("Provenance", body, "provenance")
