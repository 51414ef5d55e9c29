"""``check``: a plan (or a plan-motion answer) judged against every claim of the contract, by its own reader."""

from __future__ import annotations

import sys

import click

from .common import PATH, echo_json, joint_values


@click.command("check")
@click.argument("plan_file", type=PATH, metavar="PLAN.json")
@click.option("--scene", "scene_file", type=PATH, metavar="SCENE.toml",
              help="Judge the plan against this scene's fixtures (and robot) instead of the ones the plan names; "
                   "a plan whose scene differs fails the claim 'scene'.")
@click.option("--initial-q", "initial_q", metavar="JSON",
              help="Joint values by name the motion must start from, when the plan does not record them "
                   "(default: the robot description's home).")
@click.option("--pretty", is_flag=True, help="Indent the JSON report.")
def check_cmd(plan_file, scene_file, initial_q, pretty) -> None:
    """Check a plan (or a plan-motion answer) against every claim of the contract, independently of the planner.

    Prints a JSON report; exit 0 when every claim holds, 1 when one fails (the report
    names the claim and the step or segment), 2 when the plan is malformed. PLAN.json may be - (stdin).

    \b
    dualarm plan-pickplace ... > plan.json && dualarm check plan.json --scene scenes/demo.toml
    """
    from ..io.jsonfile import read_json_file

    initial = None if initial_q is None else joint_values(initial_q, "--initial-q")
    document = read_json_file(plan_file, "plan file", "give the output of `dualarm plan-pickplace` or `plan-motion`")
    from ..check import check_plan   # after the plan is read: a bad file is refused before the checker loads

    report = check_plan(document, scene_file, initial)
    echo_json(report.to_json(), pretty)
    if not report.ok:
        sys.exit(1)
