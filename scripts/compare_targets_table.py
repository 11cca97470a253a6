"""Markdown table of `python -m packbed.bench --compare-targets` JSON lines (one file or more):
host and generic side by side per round, with the machine each line records.

    python scripts/compare_targets_table.py docs/bench/compare-targets-*.jsonl
"""

import json
import sys
from pathlib import Path


def rows(paths: list[str]) -> list[str]:
    """One table row per JSON line, in file and line order."""
    out = ["| case | round | target | spheres | spheres/s (median) | best | seconds | CPU |",
           "| --- | ---: | --- | ---: | ---: | ---: | ---: | --- |"]
    for path in paths:
        for line in Path(path).read_text(encoding="utf-8").splitlines():
            d = json.loads(line)
            m = d["machine"]
            target = m["compile_target"]
            shown = f"host (`{target}`)" if d["target_requested"] == "host" else f"`{target}`"
            out.append(f"| {d['case']} | {d['round']} | {shown} | {d['n_spheres']:,} | "
                       f"{d['spheres_per_s']:,} | {d['spheres_per_s_best']:,} | "
                       f"{d['seconds']:.4f} | {m['cpu']} {m['cpu_family_model']}, numba "
                       f"{m['numba']} |")
    return out


if __name__ == "__main__":
    print("\n".join(rows(sys.argv[1:])))
