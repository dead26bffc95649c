"""The settings of one ``nbv.run``: a frozen :class:`RunConfig`, what config.json records of it, and
the checks that let a folder be resumed only by the same run.

The episode library (:mod:`nbv.episodes.episode`) reads its settings from a RunConfig, never from argparse;
``nbv.run`` builds one from its flags (:meth:`RunConfig.from_namespace`).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from common.cli import positive_int
from common.files import FileError
from common.lock import claim_folder, folder_moved, holds, release_folder
from nbv.episodes.acquisition import AcquisitionError, parse_acquisition
from nbv.episodes.config_file import CONFIG, upgrade_config
from nbv.fields.user import FieldError, parse_field
from nbv.policies.builtin import (
    CANDIDATES,
    GRADIENT_NEEDS_POSES,
    POLICIES,
    CandidateConfig,
    GradientConfig,
    OracleConfig,
    PolicySettings,
)
from nbv.policies.user import UserPolicyError, check_same_code, is_user_spec, parse_user_policy
from nbv.policies.user import record as record_user_policies

POOL_CANDIDATES = 10
"""candidate's pool on recorded frames: the paper's CO3D setting."""

SCORED = "candidate+scorer"
"""The built-in policy that ranks candidate's pool by a learned view scorer."""

POOL_POLICIES = ("candidate", "fvs", "random", "even", "odd", "oracle")
"""The policies of the CO3D protocol (the paper's table, with farthest view sampling beside)."""

MAX_BUDGET = 40  # the candidate pool (20 of 1000 draws, spaced) stays meaningful well below this


class RunConfigError(ValueError):
    """Flags that do not make a run; ``str()`` is the one-line reason, naming the flag."""


def parse_policies(spec: str) -> tuple[list[str], dict]:
    """``--policies``: the policy names in order and the policies of one's own among them,
    ``{name: UserPolicy}``; RunConfigError for an unknown or repeated one."""
    names, user = [], {}
    for part in (s.strip() for s in spec.split(",")):
        if part and not is_user_spec(part):
            names.append(part)
        elif part:
            try:
                own = parse_user_policy(part, POLICIES)
            except UserPolicyError as exc:
                raise RunConfigError(f"--policies: {exc}") from None
            user[own.name] = own
            names.append(own.name)
    unknown = [n for n in names if n not in POLICIES and n not in user]
    if unknown or not names:
        raise RunConfigError(f"--policies: unknown {', '.join(unknown) or '(empty)'}; choose from {', '.join(POLICIES)} "
                             f"or give one of your own as [NAME=]FILE.py:FUNCTION")
    if len(set(names)) != len(names):
        raise RunConfigError(f"--policies: {', '.join(sorted({n for n in names if names.count(n) > 1}))} given twice")
    return names, user


RESUME_KEYS = ("dataset_checksum", "checkpoint_sha256", "field", "device", "preset", "uncertainty", "scorer", "grid",
               "band_grid", "direct", "iou_points", "iou_margin", "oracle_points", "oracle_screen", "oracle_finalists",
               "seed", "gradient_steps", "psnr_views", "psnr_pixels", "budget", "sequences", "sequence_resolution",
               "candidates", "acquire", "carve")
"""The config.json keys whose values change the episodes: a folder is resumed only when they match."""



class RunFolderError(FileError):
    """An --out folder that holds another run than this one; ``str()`` is the one-line reason."""


@dataclass(frozen=True)
class RunConfig:
    """Every setting of a benchmark run (the flags of ``nbv.run``, see docs/usage.md), with the
    policies of one's own, the field and the view scorer resolved."""
    data: Path = Path("data/abc")
    checkpoint: Path = Path("checkpoints/cpu3d.pt")
    split: str = "test"
    policies: tuple[str, ...] = ("candidate", "gradient", "random", "even", "odd", "oracle")
    inits: int = 10
    budget: int = 5
    out: Path = Path("results/nbv")
    objects: int | None = None
    workers: int = 1
    ray: str | None = None               # a Ray cluster's address ("auto", "local", host:port): episodes there
    threads: int | None = None
    device: str = "cpu"
    shard: tuple[int, int] = (0, 1)
    preset: str | None = None
    field: str = "model"
    scorer: Path | None = None
    grid: int = 32
    band_grid: int | None = None
    direct: bool = False
    iou_points: int = 100000
    iou_margin: float = 0.3
    oracle_points: int = 20000
    oracle_screen: float = 0.3
    oracle_finalists: int = 2
    gradient_steps: int = 5
    psnr_views: int = 5
    psnr_pixels: int = 200
    sequences: Path | None = None        # recorded sequences (render.sequences): the frame-pool protocol
    sequence_resolution: int = 128       # their frames' side after normalising (the model's input size)
    sequence_format: str = "auto"        # which layout --sequences is read as (render.sequences.FORMATS, or auto)
    carve: bool = False                  # the model's occupancy 0 outside the acquired masks' visual hull
    candidates: int | None = None        # candidate's (and fvs's, the oracle's) pool: 20 on the sphere, 10 on a pool
    acquire: Any = None                  # nbv.episodes.acquisition.AcquisitionSpec of --acquire
    seed: int = 0
    move_other_run: bool = False
    user_policies: dict = dataclasses.field(default_factory=dict)   # {name: nbv.policies.user.UserPolicy}
    field_spec: Any = None                               # nbv.fields.user.FieldSpec, None for the model
    view_scorer: Any = None                              # nbv.scoring.scorer.LearnedScorer of --scorer
    policy_scorer: Any = None                            # the LearnedScorer of candidate+scorer

    @classmethod
    def from_namespace(cls, ns: argparse.Namespace, **resolved) -> RunConfig:
        """The RunConfig of ``nbv.run``'s parsed flags, with ``resolved`` parts: ``--policies``
        (None: the protocol's own), ``--field`` and ``--acquire`` parsed, and every combination
        checked (:meth:`check`). RunConfigError names the flag at fault."""
        values = {f.name: getattr(ns, f.name) for f in fields(cls) if hasattr(ns, f.name)}
        spec = ns.policies or ",".join(POOL_POLICIES if ns.sequences is not None else cls.policies)
        names, values["user_policies"] = parse_policies(spec)
        values["policies"] = tuple(names)
        try:
            values["field_spec"] = parse_field(ns.field)
            values["acquire"] = parse_acquisition(ns.acquire) if ns.acquire is not None else None
        except (FieldError, AcquisitionError) as exc:
            raise RunConfigError(str(exc)) from None
        run = cls(**{**values, **resolved})
        run.check()
        return run

    def check(self) -> None:
        """RunConfigError when the settings do not make a run together (what needs no file opened)."""
        if self.budget > MAX_BUDGET:
            raise RunConfigError(f"--budget {self.budget}: at most {MAX_BUDGET} (20 candidates spaced apart among 1000 draws)")
        if self.carve and self.field_spec is not None:
            raise RunConfigError(f"--carve: carves the network (--field model); --field {self.field} can carve in its "
                                 "own factory")
        if self.sequences is not None:
            if "gradient" in self.policies:
                raise RunConfigError(f"--policies gradient: {GRADIENT_NEEDS_POSES}")
            if self.field_spec is not None or self.acquire is not None:
                raise RunConfigError("--sequences: the views are the recorded frames and the reconstruction the 2D "
                                     "model; --field and --acquire are for --data")
        if self.field_spec is not None and self.direct and "gradient" in self.policies:
            raise RunConfigError(f"--direct: the gradient policy needs the occupancy's gradient, which --field "
                                 f"{self.field} need not have; drop --direct (the fast-path grid interpolates it "
                                 "differentiably)")

    def oracle_screening(self) -> dict:
        """How the oracle screens, as config.json records it: one spelling for "no screening" (the
        exact oracle: margin 0.5, as many finalists as candidates, or the direct path, which has no grid)."""
        if self.oracle_screen < 0.5 and self.oracle_finalists < CANDIDATES and not self.direct:
            return {"oracle_screen": self.oracle_screen, "oracle_finalists": self.oracle_finalists}
        return {"oracle_screen": 0.5, "oracle_finalists": None}

    @property
    def pool_size(self) -> int:
        """Candidates per decision of candidate, fvs and the oracle (the paper's: 20 on the sphere,
        10 on a CO3D frame pool)."""
        return self.candidates or (POOL_CANDIDATES if self.sequences is not None else CANDIDATES)

    def policy_settings(self) -> PolicySettings:
        """The built-in policies' configuration of this run."""
        n = self.pool_size
        return PolicySettings(candidate=CandidateConfig(candidates=n, scorer=self.view_scorer),
                              scored=CandidateConfig(candidates=n, scorer=self.policy_scorer),
                              gradient=GradientConfig(steps=self.gradient_steps),
                              oracle=OracleConfig(candidates=n, finalists=self.oracle_finalists))

    def record(self, *, dataset_checksum: str, checkpoint_sha256: str | None, device: str, device_name: str,
               preset: str, uncertainty: dict, two_d: bool) -> dict:
        """config.json of this run, given what opening the dataset, checkpoint and device found."""
        with_model = checkpoint_sha256 is not None
        record = {
            "data": str(self.data), "dataset_checksum": dataset_checksum,
            "checkpoint": str(self.checkpoint) if with_model else None, "checkpoint_sha256": checkpoint_sha256,
            "device": device, "device_name": device_name, "split": self.split, "policies": list(self.policies),
            "inits": self.inits, "budget": self.budget, "preset": preset, "uncertainty": uncertainty,
            "scorer": None if self.view_scorer is None else self.view_scorer.digest(),
            "scorer_file": None if self.scorer is None else str(self.scorer),
            "grid": self.grid, "band_grid": None if self.direct or self.band_grid in (None, self.grid) else self.band_grid,
            "direct": self.direct, "iou_points": self.iou_points, "iou_margin": self.iou_margin,
            "oracle_points": self.oracle_points, **self.oracle_screening(), "seed": self.seed,
            "supervision": "2d" if two_d else "3d", "gradient_steps": self.gradient_steps,
            "psnr_views": self.psnr_views if two_d else 0}
        if self.carve:   # (only carved runs record it: the others' configs stay as they were)
            record["carve"] = True
        if self.field_spec is not None:   # (runs of the model record no "field": their configs stay as they were)
            record["field"] = self.field_spec.record()
        if self.sequences is not None:    # (sphere runs record none of these: their configs stay as they were)
            record.update(data=None, sequences=str(self.sequences), sequence_resolution=self.sequence_resolution,
                          iou_points=None, psnr_views=None, psnr_pixels=self.psnr_pixels)
            if self.sequence_format != "auto":   # (a forced layout only: configs read as found stay as they were)
                record["sequence_format"] = self.sequence_format
        if self.candidates is not None or self.sequences is not None:
            record["candidates"] = self.pool_size
        if self.acquire is not None:
            record["acquire"] = self.acquire.record()
        if self.policy_scorer is not None:   # (only runs of candidate+scorer record it)
            record["policy_scorers"] = {SCORED: self.policy_scorer.digest()}
        return record

    def resume_record(self, record: dict) -> dict:
        """``record`` checked against the folder's config.json (exits, or moves the folder aside with
        --move-other-run, when another run is there) and merged with it: the folder's policies and
        policies of one's own after this run."""
        path = self.out / "config.json"
        check_same_run(path, record, self.move_other_run)
        record = CONFIG.stamp({**record, "policies": policies_so_far(path, list(self.policies))})
        user_policies = user_policies_so_far(path, list(self.user_policies.values()))
        if user_policies:
            record["user_policies"] = user_policies
        scorers = policy_scorers_so_far(path, record.get("policy_scorers", {}))
        if scorers:
            record["policy_scorers"] = scorers
        return record


def _earlier_config(path: Path) -> dict:
    """The folder's config.json, upgraded (nbv.episodes.config_file); {} when there is none or it was never
    written whole (nothing to protect). A newer format is a FormatError."""
    try:
        return upgrade_config(json.loads(path.read_text()), path) if path.is_file() else {}
    except json.JSONDecodeError:
        return {}


def check_same_run(path: Path, new: dict, move_aside: bool = False) -> None:
    """A folder is resumed only by the same run: settings that change results must match. With
    ``move_aside`` a folder of another run is renamed (OUT.old, OUT.old-2, ...) and OUT started afresh.
    Raises RunFolderError (one line) for another run's folder without ``move_aside``."""
    old = _earlier_config(path)
    if not old:
        return
    new_json = json.loads(json.dumps(new, default=str))
    differ = [k for k in RESUME_KEYS if old.get(k) != new_json.get(k)]
    if differ and not move_aside:
        raise RunFolderError(f"{path.parent}: holds a run with different {', '.join(differ)}; use a new --out folder "
                             f"(or --move-other-run)")
    if differ:
        out = path.parent
        aside, k = out.with_name(out.name + ".old"), 1
        while aside.exists():
            k += 1
            aside = out.with_name(f"{out.name}.old-{k}")
        held = holds(out)
        out.rename(aside)   # (its lock goes with it: OUT is claimed afresh before the old one is let go)
        out.mkdir()
        if held:
            folder_moved(out, aside)
            claim_folder(out)
            release_folder(aside)
        print(f"{out}: held a run with different {', '.join(differ)}; moved it to {aside}", file=sys.stderr)


def policy_scorers_so_far(path: Path, scorers: dict) -> dict:
    """config.json's ``policy_scorers`` ({policy: scorer digest}) after this run: those of earlier runs
    into the folder, then the new ones; RunFolderError if a policy ran there with another scorer."""
    old = _earlier_config(path).get("policy_scorers") or {}
    for policy, digest in scorers.items():
        if old.get(policy) not in (None, digest):
            raise RunFolderError(f"{path.parent}: {policy} ran there with another scorer ({old[policy]}, now {digest}); "
                                 "use a new --out folder")
    return {**old, **scorers}


def policies_so_far(path: Path, policies: list[str]) -> list[str]:
    """The folder's policies after this run: those of earlier runs into it, then the new ones."""
    old = _earlier_config(path).get("policies", [])
    return list(dict.fromkeys([*old, *policies]))


def user_policies_so_far(path: Path, policies: list) -> dict:
    """config.json's record of the policies of one's own (nbv.policies.user.record) after this run: those of
    earlier runs into the folder, then the new ones; RunFolderError if one of ``policies`` ran there with other code."""
    old = _earlier_config(path).get("user_policies") or {}
    try:
        check_same_code(old, policies, path.parent)
    except UserPolicyError as exc:
        raise RunFolderError(str(exc)) from None
    return {**old, **record_user_policies(policies)}


def add_psnr_args(p: argparse.ArgumentParser) -> None:
    """The PSNR targets of 2D models (Episode): nbv.run's metric, and nbv.tune's PSNR gains."""
    p.add_argument("--psnr-views", type=positive_int, default=RunConfig.psnr_views,
                   help="2D models: dataset views rendered for PSNR")
    p.add_argument("--psnr-pixels", type=positive_int, default=RunConfig.psnr_pixels,
                   help="2D models: random pixels per PSNR view")
