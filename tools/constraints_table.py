"""Write ``docs/constraints.md``, the constraints table, from the code
(:func:`fllwr_gym.fllwr.objectives.constraints_markdown`)::

    python -m tools.constraints_table          # docs/constraints.md
    python -m tools.constraints_table --check  # exit 1 if it is stale
"""

from __future__ import annotations

import sys
from pathlib import Path

from fllwr_gym.fllwr.objectives import constraints_markdown

TARGET = Path(__file__).resolve().parents[1] / "docs" / "constraints.md"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    text = constraints_markdown()
    if "--check" in args:
        stale = not TARGET.exists() or TARGET.read_text(encoding="utf-8") != text
        print(f"{TARGET} is {'stale: run `python -m tools.constraints_table`' if stale else 'up to date'}")
        return int(stale)
    TARGET.write_text(text, encoding="utf-8")
    print(f"wrote {TARGET}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
