"""The replay's JSON report (docs/contract.md, ``dualarm simulate``) and its verdict.

A run passes when the part ends within ``PLACE_MM`` and ``PLACE_DEG`` of the plan's goal, no holding hand
dropped it, and no robot link touched a fixture or another robot link (``self``). Contacts of the robot with the
part outside a grasp are reported, and judged by what they do to the part. Numbers are rounded to 1e-6.
"""

from __future__ import annotations

import numpy as np

from ..io.robotfile import SIDES
from .run import Outcome

PLACE_MM = 5.0
PLACE_DEG = 5.0


def _r(x: float) -> float:
    return round(float(x), 6)


def run_failures(out: Outcome) -> list[dict]:
    """The failures of one run, each ``{"t", "what"}``, earliest first."""
    found = []
    for kind, label in (("robot_fixture", "robot-fixture contact"), ("self", "self contact")):
        for (a, b), rec in out.monitor.contacts[kind].items():
            found.append({"t": rec.first_t, "what": f"{label} {a} / {b} ({rec.depth * 1000:.2f} mm deep)"})
    for drop in out.monitor.drops:
        found.append({"t": drop["t"], "what": f"the {drop['side']} hand dropped the part (it moved "
                                               f"{drop['mm']:.1f} mm in the hand, held since {drop['since']:.3f} s)"})
    if out.final_mm > PLACE_MM or out.final_deg > PLACE_DEG:
        found.append({"t": out.simulated_s, "what": f"the part ends {out.final_mm:.2f} mm and {out.final_deg:.2f} deg "
                                                    f"from the goal (at most {PLACE_MM:g} mm and {PLACE_DEG:g} deg)"})
    found.sort(key=lambda f: f["t"])
    return [{"t": _r(f["t"]), "what": f"{out.name}: {f['what']}"} for f in found]


def run_json(out: Outcome, joint_names: list[str], fingers: set[str]) -> dict:
    m = out.monitor
    # fingers press at their force limit by design (the squeeze); the torque check is the arms'
    arm = np.array([name not in fingers for name in joint_names])
    ratio, with_gravity = m.torque_ratio[0] * arm, m.torque_ratio[1] * arm
    worst = int(ratio.argmax())
    return {
        "name": out.name,
        "params": {"friction": out.params.friction, "grip_force": out.params.grip_force,
                   "timestep": out.params.timestep},
        "passed": not run_failures(out),
        "final_error": {"mm": _r(out.final_mm), "deg": _r(out.final_deg)},
        "slip": {side: {k: _r(v) for k, v in m.slips[side].items()} for side in SIDES},
        "drops": [{"side": d["side"], "t": _r(d["t"]), "mm": _r(d["mm"])} for d in m.drops],
        "contacts": {kind: [{"pair": list(pair), "first_t": _r(rec.first_t), "last_t": _r(rec.last_t),
                             "depth_mm": _r(rec.depth * 1000), "steps": rec.steps}
                            for pair, rec in sorted(pairs.items(), key=lambda kv: (kv[1].first_t, kv[0]))]
                     for kind, pairs in m.contacts.items()},
        "torque": {"max_ratio": _r(ratio[worst]), "joint": joint_names[worst],
                   "over_limit": [n for n, r in zip(joint_names, ratio) if r > 1.0],
                   "with_gravity_max_ratio": _r(with_gravity.max()),
                   "with_gravity_joint": joint_names[int(with_gravity.argmax())]},
        "tracking": {side: {k: _r(v) for k, v in m.tracking[side].items()} for side in SIDES},
        "failures": run_failures(out),
    }


def report_json(outcomes: list[Outcome], joint_names: list[str], fingers: set[str], model_info: dict) -> dict:
    """The whole report: every run, the worst one (the first failing, else the largest final error), the
    failures of all runs earliest first, and what the model conversion did."""
    runs = [run_json(o, joint_names, fingers) for o in outcomes]
    failures = sorted((f for run in runs for f in run["failures"]), key=lambda f: f["t"])
    worst = max(range(len(runs)), key=lambda i: (not runs[i]["passed"], runs[i]["final_error"]["mm"]))
    return {"status": "pass" if not failures else "fail",
            "reason": failures[0]["what"] + f" at {failures[0]['t']:.3f} s" if failures else None,
            "engine": "mujoco", **model_info, "worst": runs[worst]["name"], "failures": failures, "runs": runs}
