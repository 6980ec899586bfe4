"""``pidsynth sweep``."""

from __future__ import annotations
