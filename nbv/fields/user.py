"""Which reconstruction nbv.run drives: ``--field model|visual-hull|FILE.py:FACTORY|MODULE:FACTORY``.

* ``model`` (the default): the occupancy network of ``--checkpoint`` (nbv.fields.builtin.ModelField);
* ``visual-hull``: the visual hull of the exact masks acquired so far (nbv.fields.builtin.VisualHullField), the
  classical space-carving reconstruction, with no network and no checkpoint;
* ``FILE.py:FACTORY`` / ``MODULE:FACTORY``: a reconstruction of one's own. ``FACTORY()`` (no arguments,
  called once per process) returns an nbv.fields.Field: its ``add_view(rgb, mask, c2w)`` receives each
  acquired capture (rgb (R, R, 3) uint8, exact mask (R, R) bool, c2w (4, 4) OpenGL camera-to-world, the
  camera at distance 0.8 looking at the origin), ``pop_view()`` forgets the latest (the oracle tries its
  candidates that way), ``reset()`` starts an episode, ``snapshot()``/``restore()`` keep the shared first
  view's state, and ``predict(points)`` maps (N, 3) float32 points to (N,) occupancy
  probabilities given the views so far (the object lies in the cube [-0.4, 0.4]^3; the base class sets
  the answer to 0 outside it, so only points inside matter); the base class keeps the views (``self.views``) and implements the
  rest, so a subclass that only overrides ``predict`` works (or ``_occupancy``, its older name). ``examples/fields.py`` has one.

Every policy, the uncertainty renderer, the oracle and the IoU then work on that field as they do on the
model (the fast-path grid samples it). A field of one's own is recorded in config.json with the sha256 of
its source file; a folder is resumed only with the same field and code.
"""
from __future__ import annotations

from dataclasses import dataclass

from common.plugin import PluginError, load_function, split_target
from nbv.fields.builtin import Field, VisualHullField

BUILT_IN = ("model", "visual-hull")


class FieldError(PluginError):
    """A --field that cannot be used; the message is one line naming it."""


@dataclass(frozen=True)
class FieldSpec:
    """A --field other than the model: ``visual-hull`` or a factory of one's own."""
    name: str                    # "visual-hull", or TARGET:FUNCTION as given
    target: str | None = None    # an absolute .py path or a module name (None: built in)
    function: str | None = None
    sha256: str | None = None    # of the factory's source file

    def record(self) -> dict:
        """What config.json keeps of it (resuming needs all of it equal)."""
        return {"field": self.name, "target": self.target, "function": self.function, "sha256": self.sha256}


def parse_field(spec: str) -> FieldSpec | None:
    """None for ``model``; otherwise a FieldSpec whose factory loads; FieldError with a one-line reason."""
    if spec == "model":
        return None
    if spec == "visual-hull":
        return FieldSpec(spec)
    if ":" not in spec:
        raise FieldError(f"--field {spec!r}: choose {' or '.join(BUILT_IN)}, or FILE.py:FACTORY / MODULE:FACTORY")
    try:
        target, function = split_target(f"--field {spec!r}", spec)
        _, sha = load_function(target, function, f"--field {spec!r}")
    except PluginError as exc:
        raise FieldError(str(exc)) from None
    return FieldSpec(spec, target, function, sha)


def field_spec_of(record: dict) -> FieldSpec:
    """The FieldSpec of a run's config.json ``field`` entry (FieldSpec.record)."""
    return FieldSpec(record["field"], record.get("target"), record.get("function"), record.get("sha256"))


def make_field(spec: FieldSpec):
    """A fresh nbv.fields.builtin.Field of ``spec``; FieldError when the factory fails or returns something else."""
    if spec.target is None:
        return VisualHullField()
    label = f"--field {spec.name!r}"
    try:
        factory, _ = load_function(spec.target, spec.function, label)
        field_ = factory()
    except PluginError as exc:
        raise FieldError(str(exc)) from None
    except Exception as exc:   # the user's factory: one line naming it
        raise FieldError(f"{label}: {spec.function}() failed: {type(exc).__name__}: {exc}") from None
    if not isinstance(field_, Field):
        raise FieldError(f"{label}: {spec.function}() returned a {type(field_).__name__}, not an nbv.fields.builtin.Field")
    return field_
