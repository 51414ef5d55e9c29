"""``check``: a plan (or a plan-motion answer) judged against every claim of the contract, by its own reader."""

from __future__ import annotations

import sys

import click

from .common import PATH, contact_flags, echo_json, joint_values


@click.command("check")
@click.argument("plan_file", type=PATH, metavar="PLAN.json")
@click.option("--scene", "scene_file", type=PATH, metavar="SCENE.toml",
              help="Judge the plan against this scene's fixtures (and robot) instead of the ones the plan names; "
                   "a plan whose scene differs fails the claim 'scene'.")
@click.option("--initial-q", "initial_q", metavar="JSON",
              help="Joint values by name the motion must start from; they win over the initial_q the plan records "
                   "(a note in the report says when the two differ). Default: the plan's, else the robot's home.")
@click.option("--friction", type=float, metavar="MU",
              help="Your friction limit (>= 0 and <= 10, default 0.5): stability is judged with it, or the plan's own "
                   "if smaller.")
@click.option("--sink-allowance", "sink_allowance", type=float, metavar="M",
              help="How deep (m) a resting object may sink (default 0.002), or the plan's own if smaller.")
@click.option("--band", type=float, metavar="M",
              help="The touching set's band (m, default 0.0002), or the plan's own if smaller.")
@click.option("--summary", is_flag=True,
              help="Print a few lines instead of the JSON report: the plan's steps and arms, its motion's duration "
                   "and the verdict with the first failures (the exit code is the same).")
@click.option("--pretty", is_flag=True, help="Indent the JSON report.")
def check_cmd(plan_file, scene_file, initial_q, friction, sink_allowance, band, summary, pretty) -> None:
    """Check a plan (or a plan-motion answer) against every claim of the contract, independently of the planner.

    Prints a JSON report; exit 0 when every claim holds, 1 when one fails (the report
    names the claim and the step or segment), 2 when the plan is malformed. PLAN.json may be - (stdin).
    Contact is judged with your limits (the flags, else the defaults), not with looser ones the plan
    claims: a note names each such claim.

    \b
    dualarm plan-pickplace ... > plan.json && dualarm check plan.json --scene scenes/demo.toml
    """
    from ..io.jsonfile import read_json_file

    initial = None if initial_q is None else joint_values(initial_q, "--initial-q")
    limits = contact_flags({"friction": friction, "sink_allowance": sink_allowance, "band": band})
    document = read_json_file(plan_file, "plan file", "give the output of `dualarm plan-pickplace` or `plan-motion`")
    from ..check import check_plan   # after the plan is read: a bad file is refused before the checker loads

    if summary:
        report, text = check_plan(document, scene_file, initial, limits=limits, summary=str(plan_file))
        click.echo(text)
    else:
        report = check_plan(document, scene_file, initial, limits=limits)
        echo_json(report.to_json(), pretty)
    if not report.ok:
        sys.exit(1)
