"""Loops shared by the export tests: recurrences from discretize_pid over structures and methods."""

from __future__ import annotations

import math

from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.export import AntiWindup, ExportLoop

DT = 0.01

# (id, gains, method)
GAIN_CASES = [
    ("pi_tustin", PIDGains(kp=2.0, ki=10.0), "tustin"),
    ("pid_tustin", PIDGains(kp=1.2, ki=4.0, kd=0.08, tf=0.02), "tustin"),
    ("pid_2dof_backward", PIDGains(kp=1.5, ki=6.0, kd=0.05, tf=0.015, b=0.6, c=0.0), "backward"),
    ("pid_zoh", PIDGains(kp=0.8, ki=3.0, kd=0.04, tf=0.01), "zoh"),
    ("pid_matched", PIDGains(kp=1.0, ki=2.5, kd=0.03, tf=0.02), "matched"),
    ("pi_forward", PIDGains(kp=0.5, ki=8.0, b=0.5), "forward"),
    ("pd_tustin", PIDGains(kp=1.0, kd=0.05, tf=0.01), "tustin"),
    ("p_only", PIDGains(kp=0.7), "tustin"),
]


def make_loop(case_id: str, name: str | None = None, **features) -> ExportLoop:
    """The ExportLoop of a case, with the implementation features given."""
    _, gains, method = next(c for c in GAIN_CASES if c[0] == case_id)
    rec = discretize_pid(gains, DT, method)
    return ExportLoop(name or case_id, rec.br, rec.by, rec.a, DT, method, **features)


# (id, features) exercising every semantic branch
FEATURES = [
    ("linear", {}),
    ("clamp", {"u_min": -0.8, "u_max": 1.1, "anti_windup": AntiWindup.CLAMPING}),
    ("backcalc", {"u_min": -0.9, "u_max": 0.9, "anti_windup": AntiWindup.BACK_CALCULATION, "tracking_time": 0.05}),
    ("none_rate", {"u_min": -1.0, "u_max": 1.0, "rate_limit": 20.0, "anti_windup": AntiWindup.NONE}),
    ("clamp_rate", {"u_min": -0.5, "u_max": math.inf, "rate_limit": 35.0}),
]


def all_loops() -> list[tuple[str, ExportLoop]]:
    """Every gain case with every feature set, as (id, loop)."""
    return [
        (f"{cid}-{fid}", make_loop(cid, f"{cid}_{fid}", **feat)) for cid, _, _ in GAIN_CASES for fid, feat in FEATURES
    ]
