"""``pidsynth batch amigo``."""

from __future__ import annotations
