"""The README's examples write their files under databases/ (ignored by git) or /tmp, never into the checkout's root
(issue 24: ten files were left there), and `make demo` prints a summary, not the plan."""

import re

from conftest import ROOT

WRITES = re.compile(r"(?:--out|--glb|--film|>)\s+([^\s|&;)]+)")


def example_blocks():
    return re.findall(r"```[a-z]*\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)


def test_every_example_writes_under_databases_or_tmp():
    """Relative paths an example writes start with databases/ (an absolute one, /tmp/... or a cluster's shared
    folder, is the user's to choose); a synopsis line (``[--flag ...]``) or an upper-case name (``PLAN.json``) is a
    placeholder, not a file."""
    written = [path for block in example_blocks() for line in block.splitlines() if " [--" not in line
               for path in WRITES.findall(line.split(" #")[0])]
    assert len(written) >= 20, written
    elsewhere = [p for p in written if not p.startswith(("databases/", "/", '"$'))
                 and not re.fullmatch(r"[A-Z_]+\.\w+", p)]
    assert not elsewhere, elsewhere


def test_make_demo_prints_a_summary_not_the_plan():
    demo = re.search(r"^demo:.*?(?=^\S)", (ROOT / "Makefile").read_text(), flags=re.S | re.M).group(0)
    assert "cat databases/demo_plan.json" not in demo
    assert "> databases/demo_plan.json" in demo and "check databases/demo_plan.json --scene scenes/demo.toml --summary" in demo
