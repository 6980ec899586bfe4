"""Spec texts and checks shared by the run, report, sweep and interruption tests."""

from __future__ import annotations

import re
from pathlib import Path

#: a sampled PI loop on the AMIGO batch's FOPDT with K = T = L = 1, tuned in about a second
FOPDT_PI_SPEC = """
schema: 1
name: NAME
plant:
  fopdt: {K: 1, T: 1 s, L: 1 s}
sample_time: 50 ms
controller:
  loops:
    - {output: 0, structure: pi}
scenarios:
  - {name: step, size: 1}
horizon: 20 s
requirements:
  - {type: overshoot, limit: 10 %}
  - {type: ms, limit: 1.6}
start:
  rules: [amigo]
"""

# any scheme-qualified or protocol-relative reference, any stylesheet or script pulled from elsewhere
EXTERNAL = [
    re.compile(r"https?:", re.IGNORECASE),
    re.compile(r"ftp:", re.IGNORECASE),
    re.compile(r"""(?:src|href|action|data)\s*=\s*["']?//""", re.IGNORECASE),
    re.compile(r"""\bsrc\s*=""", re.IGNORECASE),
    re.compile(r"@import", re.IGNORECASE),
    re.compile(r"<link\b", re.IGNORECASE),
    re.compile(r"""url\(\s*["']?(?!#)""", re.IGNORECASE),
]


def fopdt_pi_spec(name: str) -> str:
    """:data:`FOPDT_PI_SPEC` under another spec name."""
    return FOPDT_PI_SPEC.replace("name: NAME", f"name: {name}")


def file_snapshot(directory: Path) -> dict[str, bytes]:
    """Every file below ``directory`` (relative path -> bytes), to compare runs byte for byte."""
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}
