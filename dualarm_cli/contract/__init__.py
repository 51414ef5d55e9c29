"""The records a user sees and their one reader and writer each (docs/contract.md is their reference).

- :mod:`.fields`: the field checks every reader uses (finite numbers, strings, paths, joint maps);
- :mod:`.contact`: the contact parameters (``"contact_params"``) and their one rule;
- :mod:`.placement`: the placement line of ``plan-place`` and the goal candidates read from it;
- :mod:`.motion`: a motion and the ``holding`` table of its segments and of a plan's steps;
- :mod:`.plan`: the plan of ``plan-pickplace`` and the answer of ``plan-motion``.

``dualarm check`` reads plans with its own reader (``check/document.py``), by design.
"""
