"""``pidsynth batch convex``."""

from __future__ import annotations
