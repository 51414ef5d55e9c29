"""bench/readme.py cuts the README's blocks into the commands a shell would run, with the exit statuses their
comments allow, skips synopses and servers, and adds up the time limits of a pipeline's planning commands."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from readme import commands, limit, skipped  # noqa: E402

README = '''Some prose.

```
dualarm plan-pickplace --object-db DB.h5 --scene SCENE.toml [--time-limit S]
```

```
dualarm plan-place --object-db databases/a.h5 \\
    --top 1 \\
| dualarm plan-pickplace --object-db databases/a.h5 --goal - --time-limit 4 > databases/plan.json
# a limit too short for any plan: exit 1
dualarm plan-pickplace --object-db databases/a.h5 --time-limit 0.2
dualarm plan-pickplace --object-db databases/a.h5 | dualarm check -
python -c "import json
print(1)"
cat > databases/q.jsonl <<'END'
{"id": 1}
END
dualarm simulate databases/plan.json --trajectory databases/renamed.csv
# Error: --trajectory databases/renamed.csv: names joints the plan does not have
dualarm view databases/plan.json
dualarm view databases/plan.json --record databases/plan.viser
```
'''


def test_the_readme_is_cut_into_the_commands_a_shell_runs_with_their_allowed_exits():
    found = commands(README)
    heads = [c.split()[0:2] for c, _ in found]
    assert heads == [["dualarm", "plan-pickplace"], ["dualarm", "plan-place"], ["dualarm", "plan-pickplace"],
                     ["dualarm", "plan-pickplace"], ["python", "-c"], ["cat", ">"], ["dualarm", "simulate"],
                     ["dualarm", "view"], ["dualarm", "view"]], heads
    (synopsis, _), (pipeline, a), (short, b), (checked, _), (python, _), (heredoc, _), (_, c), (server, _), \
        (record, _) = found
    assert "| dualarm plan-pickplace" in pipeline and a == {0}
    assert b == {0, 1} and c == {0, 2}
    assert python.endswith('print(1)"') and heredoc.endswith("END")
    assert skipped(synopsis) == "a synopsis" and skipped(server) == "a server that runs until stopped"
    assert skipped(pipeline) is None and skipped(record) is None
    assert limit(pipeline) == (10.0 + 1.0) + (4.0 + 1.0) and limit(short) == 1.2 and limit(record) is None
    assert limit(checked) is None
