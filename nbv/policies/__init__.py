"""How the next view is chosen: the built-in policies (``builtin``) and one's own (``user``). What a
user's policy needs is here: ``from nbv.policies import CANDIDATES, Decision, admissible_positions``."""
from nbv.policies.builtin import CANDIDATES, MIN_SQ_DIST, Decision, ViewOffer, admissible_positions

__all__ = ["CANDIDATES", "MIN_SQ_DIST", "Decision", "ViewOffer", "admissible_positions"]
