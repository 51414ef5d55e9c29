"""The manipulation graph (Harada, Sec. I and III): any sequence of grasp changes, found by search.

One concept a module, named as the paper and docs/graph.md name them:

- :mod:`.query`: one query (start, goal candidates, seed, initial configuration, time limit)
  and its clock (timing, deadline);
- :mod:`.strategy`: the grasp changes a plan may make (``auto`` or a forced sequence);
- :mod:`.postures`: the posture search (Algorithm 1's grasp filters by IK and collision at an
  object pose) and the key postures of a plan;
- :mod:`.states`: the nodes: object state, holding state, phase;
- :mod:`.table_placements`: the put-down placements on the fixtures;
- :mod:`.costs`: the edges' weights, lower bounds of the motions' durations;
- :mod:`.tables`: the tables the search reads (reach, take, release, regrasp, carry, pairs);
- :mod:`.bounds`: A*'s lower bounds of what a plan still needs;
- :mod:`.edges`: the search state, the edge, its batch, and the view an edge kind sees;
- :mod:`.kinds`: one module per edge kind (pick, transfer, air join, air leave, rest regrasp,
  rest join, rest leave);
- :mod:`.checks`: the lazy checks of two-handed postures (collision, equilibrium);
- :mod:`.motions`: the edge motions, planned once per query;
- :mod:`.search`: A* with lazy edges, LazySP along whole paths, why there is no plan;
- :mod:`.manipulation`: :func:`~.manipulation.plan_manipulation`, one goal candidate's plan.
"""
