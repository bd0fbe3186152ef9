"""The two teams of the hunting game, named in one place.

Every module that needs the team names imports them from here; the sizes come from the
env (``AUVHuntEnv.group_map``), never from a literal.
"""

HUNTERS = "hunters"
EVADER = "evader"
#: the teams in the order of the joint action ``a_-i`` and of the global state
GROUPS = (HUNTERS, EVADER)
