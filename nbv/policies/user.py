"""Policies of your own in the benchmark: ``nbv.run --policies random,oracle,NAME=FILE.py:FUNCTION``.

A policy spec is ``[NAME=]TARGET:FUNCTION``: TARGET a Python file (``path/to/policies.py``, relative to
the working directory) or an importable module (``mypackage.policies``); NAME (letters, digits, ``_``,
``-``; default: the function's name) is what ``episodes.csv``, the tables and the plots call it, and must
not be a built-in policy's name. The function is called once per decision:

    def my_policy(field, acquired, rng, cfg):
        ...
        return position          # (3,) camera position, or an nbv.policies.builtin.Decision

* ``field``: the reconstruction after the views acquired so far (nbv.fields.builtin.Field):
  ``field.occupancy(points)`` maps (N, 3) float32 points to (N,) occupancy probabilities, 0 outside
  the cube [-0.4, 0.4]^3 that holds the object (on nbv.run's fast-path grid, as the built-in
  policies see it);
* ``acquired``: (K, 3) float64 camera positions acquired so far, the first one shared by every policy
  of the (object, init);
* ``rng``: a numpy Generator seeded for this (object, init, policy) episode: use it, not global
  randomness, and a re-run repeats the episode;
* ``cfg``: the run's nbv.scoring.uncertainty.UncertaintyConfig for this step (what ``candidate`` scores with:
  ``nbv.policies.builtin.position_uncertainty(field, torch.as_tensor(p), cfg)``).

The position is moved radially onto the camera sphere (radius 0.8, looking at the origin, z up) and
acquired as a new Mitsuba capture, as every policy's is; a ``Decision`` may also carry the candidates it
considered and their scores, recorded in the ``candidate_uncertainty`` column. ``examples/policies.py``
has four. The policy's source file is hashed into the run's ``config.json``: a folder is resumed only
with the same code for a policy it already ran.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from common.plugin import PluginError, load_function, split_target
from common.protocol import RADIUS
from nbv.policies.builtin import Decision, Policy

NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")


class UserPolicyError(PluginError):
    """A policy of one's own that cannot be used or failed; the message is one line naming it."""


@dataclass(frozen=True)
class UserPolicy:
    name: str       # as recorded in episodes.csv
    target: str     # an absolute .py path or a module name
    function: str
    sha256: str     # of the source file that defines the function

    @property
    def spec(self) -> str:
        return f"{self.name}={self.target}:{self.function}"


def is_user_spec(spec: str) -> bool:
    """Whether a --policies entry names a policy of one's own (TARGET:FUNCTION) rather than a built-in one."""
    return ":" in spec


def parse_user_policy(spec: str, builtin: tuple[str, ...]) -> UserPolicy:
    """``[NAME=]TARGET:FUNCTION`` -> a UserPolicy whose function loads and is callable; raises
    UserPolicyError with a one-line reason."""
    name, _, rest = spec.partition("=") if "=" in spec.split(":", 1)[0] else ("", "", spec)
    try:
        target, function = split_target(f"policy {spec!r}", rest)
        name = name or function
        if not NAME.fullmatch(name):
            raise PluginError(f"policy {spec!r}: name {name!r}: use letters, digits, _ and - (starting with a letter)")
        if name in builtin:
            raise PluginError(f"policy {spec!r}: {name!r} is a built-in policy's name; give it another (NAME=...)")
        _, sha = load_function(target, function, f"policy {spec!r}")
    except PluginError as exc:
        raise UserPolicyError(str(exc)) from None
    return UserPolicy(name, target, function, sha)


def as_policy(policy: UserPolicy) -> Policy:
    """``policy`` with the one signature every policy has (nbv.policies.builtin.Policy)."""
    return partial(user_decision, policy)


def user_decision(policy: UserPolicy, field_, acquired: np.ndarray, rng, cfg) -> Decision:
    """One decision of ``policy``: its function's answer as an nbv.policies.builtin.Decision on the camera
    sphere. A policy that raises, or answers something that is not a finite non-zero (3,) position,
    is a UserPolicyError naming it."""
    try:
        fn, _ = load_function(policy.target, policy.function, f"policy {policy.spec!r}")
    except PluginError as exc:
        raise UserPolicyError(str(exc)) from None
    label = f"policy {policy.name} ({policy.target}:{policy.function})"
    views = len(field_.views)
    try:
        out = fn(field_, acquired.copy(), rng, cfg)
    except Exception as exc:   # the user's code: one line naming the policy, not a traceback of the run
        raise UserPolicyError(f"{label} failed after {len(acquired)} acquired views: {type(exc).__name__}: {exc}") from None
    if len(field_.views) != views:
        raise UserPolicyError(f"{label} changed the field's views ({views} -> {len(field_.views)}); a policy only "
                              "reads the reconstruction (pop every view it adds)")
    try:
        d = out if isinstance(out, Decision) else Decision(np.asarray(out, dtype=np.float64).copy(), float("nan"))
        p = np.asarray(d.position, dtype=np.float64)
        candidates = np.asarray(d.candidates, dtype=np.float64).reshape(-1, 3)
        scores = np.asarray(d.candidate_uncertainty, dtype=np.float64).reshape(-1)
        uncertainty = float(d.uncertainty)
    except (TypeError, ValueError) as exc:
        raise UserPolicyError(f"{label} answered {out!r}: not a (3,) camera position or a Decision ({exc})") from None
    if p.shape != (3,) or not np.isfinite(p).all() or np.linalg.norm(p) < 1e-9:
        raise UserPolicyError(f"{label} answered {out!r}: expected a finite, non-zero (3,) camera position")
    return Decision(RADIUS * p / np.linalg.norm(p), uncertainty, candidates, scores)


def check_same_code(recorded: dict, policies: list[UserPolicy], where: Path) -> None:
    """Refuse (UserPolicyError) to resume a folder whose run recorded other code for one of ``policies``:
    ``recorded`` is its config.json's ``user_policies`` ({name: {"spec", "sha256"}})."""
    for p in policies:
        old = recorded.get(p.name)
        if old is not None and (old.get("sha256") != p.sha256 or old.get("function") != p.function):
            raise UserPolicyError(f"{where}: policy {p.name} ran there with other code ({old.get('spec')}, "
                                  f"sha256 {str(old.get('sha256'))[:12]}); use a new --out folder or another NAME=")


def record(policies: list[UserPolicy]) -> dict:
    """{name: {"spec", "function", "sha256"}}: what config.json keeps of each policy of one's own."""
    return {p.name: {"spec": p.spec, "function": p.function, "sha256": p.sha256} for p in policies}
