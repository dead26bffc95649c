"""Replays of an nbv.run folder's episodes for eval.analyse, one episode per work item.

A :class:`Replayer` holds what every replay needs (the network, its fields, the object in hand and
its Mitsuba scenes) and is built once per process: this one, or a Ray actor's (common.cluster), so
that a replay is the same computation wherever it runs. An item is ``(kind, object, init, rows,
keep_images)``: ``kind`` "candidate" (every candidate of every decision: its uncertainty, true view
error and measured IoU gain, nbv.episodes.decisions) or "gradient" (every iterate of the gradient policy:
the ascent directions of the predicted uncertainty and of the true error).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eval.error_gradients import TrueErrorGradient, cosine, tangent, uncertainty_gradient
from model.checkpoint import load_model
from model.device import resolve_device
from nbv.episodes.acquisition import acquire, first_position
from nbv.episodes.decisions import replay_episode
from nbv.episodes.episode import Episode, iou_after_each, policy_rng, set_threads
from nbv.fields.builtin import CachedField, ModelField
from nbv.policies.builtin import GradientConfig, PolicySettings, builtin_policy, decide
from nbv.scoring.uncertainty import load_preset
from render.dataset import object_dir

GRADIENT_FIELDS = ["object", "init", "step", "iterate", "x", "y", "z", "uncertainty", "true_error",
                   "cosine", "grad_u_x", "grad_u_y", "grad_u_z", "grad_e_x", "grad_e_y", "grad_e_z",
                   "fd_rel_error", "iou_after", "zero_step_iou_change", "zero_step_cosine"]
"""Per iterate of a replayed gradient decision: its position, predicted uncertainty and true view error,
the two ascent directions on the sphere and their cosine, the IoU after acquiring that iterate's
view (a Mitsuba capture: whether a step moved toward a view that lowers the reconstruction's error
more), and at the first iterate of each decision the finite-difference check and the step of size
0: the same capture and gradient measured again at the same position (IoU change and cosine; 0
and the first cosine when the measurement is exact)."""


@dataclass(frozen=True)
class ReplaySettings:
    """What a replay reads: the run's config.json (``run``), the dataset and checkpoint (paths every
    worker sees), the device, the IoU points of a candidate's gain and the threads per process."""
    run: dict
    data: Path
    checkpoint: Path
    device: str
    iou_points: int
    threads: int


class Replayer:
    """``replayer(item) -> (rows, pictures)`` for items ``(kind, object, init, episode_rows, keep_images)``."""

    def __init__(self, settings: ReplaySettings, model=None):
        set_threads(settings.threads)
        if model is None:
            model = load_model(settings.checkpoint)[0].to(resolve_device(settings.device))
        self.settings, self.cfg = settings, load_preset(settings.run["preset"])
        self.base = ModelField(model)
        self.decision_field = self.base if settings.run.get("direct") else CachedField(self.base, int(settings.run["grid"]))
        self._episode: tuple[str, Episode] | None = None
        self._error_gradient: tuple[str, TrueErrorGradient] | None = None

    def episode(self, object_id: str) -> Episode:
        """The object's ground truth, kept while the items stay on one object."""
        if self._episode is None or self._episode[0] != object_id:
            self._episode = (object_id, Episode(object_dir(self.settings.data, object_id), self.settings.iou_points))
        return self._episode[1]

    def error_gradient(self, object_id: str) -> TrueErrorGradient:
        if self._error_gradient is None or self._error_gradient[0] != object_id:
            mesh = str(object_dir(self.settings.data, object_id) / "mesh.ply")
            self._error_gradient = (object_id, TrueErrorGradient(mesh, self.cfg.resolution))
        return self._error_gradient[1]

    def __call__(self, item) -> tuple[list[dict], list[dict]]:
        kind, object_id, init, episode_rows, keep_images = item
        ep = self.episode(object_id)
        if kind == "candidate":
            return replay_episode(ep, init, episode_rows, self.base, self.decision_field, self.cfg, self.settings.run,
                                  self.settings.iou_points, keep_images=keep_images)
        return self.gradient_rows(ep, init), []

    def gradient_rows(self, ep: Episode, init: int) -> list[dict]:
        """Rows for every iterate of every decision of one gradient episode (replayed from its seeds)."""
        run, field_, teg = self.settings.run, self.decision_field, self.error_gradient(ep.object_id)
        rng = policy_rng(ep.object_id, init, "gradient", run["seed"])
        field_.reset()
        first = first_position(ep.object_id, init, run["seed"])
        acquire(ep, field_, init, first)
        acquired, out = [first], []
        gradient = builtin_policy("gradient", PolicySettings(gradient=GradientConfig(steps=int(run.get("gradient_steps", 5)))))
        for step in range(2, run["budget"] + 1):
            cfg = self.cfg.for_selection(step - 1)
            d = decide(gradient, field_, np.array(acquired), rng, cfg)
            iou_after = iou_after_each(ep, field_, self.base, init, d.candidates, self.settings.iou_points)
            for it, (pos, u) in enumerate(zip(d.candidates, d.candidate_uncertainty, strict=False)):
                gu = tangent(uncertainty_gradient(field_, pos, cfg), pos)
                E, ge = teg.value_and_grad(field_, pos, cfg)
                fd_rel = float("nan")
                if step == 2 and it == 0:
                    fd = teg.finite_difference(field_, pos, cfg)
                    fd_rel = float(np.linalg.norm(ge - fd) / max(np.linalg.norm(fd), 1e-12))
                ge_t = tangent(ge, pos)
                zero = {"zero_step_iou_change": float("nan"), "zero_step_cosine": float("nan")}
                if it == 0:   # a step of size 0: the measurement repeated where it stands
                    (again,) = iou_after_each(ep, field_, self.base, init, [pos], self.settings.iou_points)
                    zero = {"zero_step_iou_change": again - iou_after[0],
                            "zero_step_cosine": cosine(tangent(uncertainty_gradient(field_, pos, cfg), pos),
                                                       tangent(teg.value_and_grad(field_, pos, cfg)[1], pos))}
                out.append({"object": ep.object_id, "init": init, "step": step, "iterate": it,
                            "x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2]), "uncertainty": float(u),
                            "true_error": E, "cosine": cosine(gu, ge_t),
                            **{f"grad_u_{a}": float(v) for a, v in zip("xyz", gu, strict=False)},
                            **{f"grad_e_{a}": float(v) for a, v in zip("xyz", ge_t, strict=False)}, "fd_rel_error": fd_rel,
                            "iou_after": iou_after[it], **zero})
            acquire(ep, field_, init, d.position)
            acquired.append(d.position)
        return out
