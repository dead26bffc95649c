"""The reconstructions a policy looks through: the network (``builtin.ModelField`` and its cached and
ensemble forms), the visual hull, and one's own (``user``). ``Field`` is the base class a user's
field subclasses: ``from nbv.fields import Field``."""
from nbv.fields.builtin import Field

__all__ = ["Field"]
