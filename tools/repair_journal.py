"""A repaired copy of a damaged journal file, and a report of what it could not keep.

The journal is only read. Every intact record is kept and keeps the trial it was written for; a
damaged CREATE record is rebuilt in place (so no later trial takes another's records), a damaged
record of a trial is dropped (the trial is failed where that leaves it unfinished). Check the report,
then put the copy in place of the journal:

    fllwr repair-journal --journal runs/sweeps/journal.log
    mv runs/sweeps/journal.log runs/sweeps/journal.log.damaged
    mv runs/sweeps/journal.log.repaired runs/sweeps/journal.log
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fllwr_gym.command_line import cli_main, field, parse
from fllwr_gym.errors import UsageError
from fllwr_gym.param_sets import write_text_atomic
from fllwr_gym.tuning.journal import repair_copy
from fllwr_gym.tuning.storage import DEFAULT_JOURNAL


@dataclass(frozen=True)
class Args:
    journal: Path = field(DEFAULT_JOURNAL, "the damaged journal file (only read)", path="input")  # noqa: RUF009
    out: Path | None = field(  # noqa: RUF009
        None, "the repaired copy; default JOURNAL.repaired (must not exist)", path="output-file"
    )
    report: Path | None = field(None, "the report; default OUT.txt", path="output-file")  # noqa: RUF009


@cli_main
def main() -> None:
    args = parse(Args, description=__doc__)
    out = args.out or args.journal.with_name(args.journal.name + ".repaired")
    report = args.report or out.with_name(out.name + ".txt")
    if not args.journal.is_file():
        raise UsageError(f"--journal {args.journal}: no such file")
    for flag, path in (("--out", out), ("--report", report)):
        if path.exists():
            raise UsageError(f"{flag} {path} exists; remove it or name another file")
        if not path.parent.is_dir():
            raise UsageError(f"{flag} {path}: folder {path.parent} does not exist")
    try:
        result = repair_copy(args.journal, out)
    except OSError as error:
        raise UsageError(f"repair of {args.journal}: {error.strerror or error}") from None
    text = result.text()
    write_text_atomic(report, text)
    print(text, end="")
    print(f"report: {report}; the journal {args.journal} is unchanged: check the copy, then move it in place")


if __name__ == "__main__":
    main()
