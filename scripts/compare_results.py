"""Compare two folders of ``pidsynth run`` outputs, ignoring wall-clock timings.

Usage::

    python scripts/compare_results.py BEFORE AFTER

Each folder holds one sub-folder per run (``result.json`` and ``export/``).
Every ``result.json`` must be equal key by key (the first folder's texts read
with ``RENAMES``), apart from keys that hold
timings (``*_time_s``, ``*_s`` seconds); every exported file byte for byte.
Exit code 0 when all agree, 1 otherwise (each difference printed on one line).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

#: (old, new) wording of older outputs rewritten before comparing, when a release renames a text
RENAMES: tuple[tuple[str, str], ...] = ()

#: keys whose values are wall-clock measurements
TIMING_KEYS = frozenset({"solve_time_s", "build_time_s", "time_s", "wall_time_s", "elapsed_s"})


def _differences(a: object, b: object, where: str) -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            if key in TIMING_KEYS or key.endswith("_time_s"):
                continue
            if key not in a or key not in b:
                out.append(f"{where}.{key}: present on one side only")
                continue
            out.extend(_differences(a[key], b[key], f"{where}.{key}"))
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items against {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in _differences(x, y, f"{where}[{i}]")]
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return []
    if isinstance(a, str):
        for old, new in RENAMES:
            a = a.replace(old, new)
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


def compare(before: Path, after: Path) -> list[str]:
    """Every difference between two folders of runs, one line each."""
    problems = []
    runs = sorted(p.name for p in before.iterdir() if (p / "result.json").is_file())
    if not runs:
        return [f"{before}: no run folders with a result.json"]
    for name in runs:
        old, new = before / name, after / name
        if not (new / "result.json").is_file():
            problems.append(f"{name}: missing in {after}")
            continue
        a = json.loads((old / "result.json").read_text())
        b = json.loads((new / "result.json").read_text())
        problems.extend(f"{name}: result.json{d}" for d in _differences(a, b, ""))
        for f in sorted((old / "export").rglob("*")) if (old / "export").is_dir() else []:
            if f.is_file():
                g = new / f.relative_to(old)
                if not g.is_file() or g.read_bytes() != f.read_bytes():
                    problems.append(f"{name}: {f.relative_to(old)} differs")
    return problems


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[0])
        print("usage: python scripts/compare_results.py BEFORE AFTER")
        return 2
    problems = compare(Path(argv[0]), Path(argv[1]))
    for line in problems:
        print(line)
    print("identical apart from timings" if not problems else f"{len(problems)} differences")
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
