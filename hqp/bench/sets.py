"""The benchmark's problem sets, by name (``hqp bench --set``), in the order reports list them."""

#: missions: the single-robot missions' hierarchies, recorded from runs; team-missions: the team
#: missions'; random, teams, feasible: generated (hqp.bench.problems)
SETS = ("missions", "team-missions", "random", "teams", "feasible")
