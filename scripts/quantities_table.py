"""The table of per-packing quantities in docs/output-format.md, from packbed.quantities.

    python scripts/quantities_table.py          # print it
    python scripts/quantities_table.py --write  # replace it in docs/output-format.md

tests/test_quantities.py fails while the document's table differs from the registry's.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from packbed.quantities import markdown_table

DOC = Path(__file__).resolve().parents[1] / "docs" / "output-format.md"
BLOCK = re.compile(r"(<!-- quantities: begin.*?-->\n).*?(<!-- quantities: end -->)", re.DOTALL)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"replace the table in {DOC}")
    args = parser.parse_args()
    table = markdown_table()
    if not args.write:
        print(table, end="")
        return
    text = DOC.read_text(encoding="utf-8")
    if not BLOCK.search(text):
        raise SystemExit(f"{DOC}: no '<!-- quantities: begin -->' ... '<!-- quantities: end -->'")
    DOC.write_text(BLOCK.sub(lambda m: m.group(1) + table + m.group(2), text), encoding="utf-8")


if __name__ == "__main__":
    main()
