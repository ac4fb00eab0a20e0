"""``python -m fllwr_gym.fllwr.model [--out DIR]``: write the default FLLWR MJCF (``fllwr.xml``,
``scene.xml``), by default into the repository's ``assets/``."""

from __future__ import annotations

import argparse
from pathlib import Path

from fllwr_gym.fllwr.model.mjcf import write_assets


def main() -> None:
    parser = argparse.ArgumentParser(description="Write the default FLLWR MJCF (fllwr.xml, scene.xml).")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[3] / "assets")
    args = parser.parse_args()
    for path in write_assets(args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
