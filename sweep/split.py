"""The design/validation split of the linear space (issue 14): which points an optimizer may see.

Every point of the scenario space falls into the **design set** or the **validation set**:

* a point that is one of the retuning's own operating points (the model set of
  :func:`interarea.design.procedure.retune.model_set_rows`, Tables V-VII) is in the design set --
  the optimizer has seen it, whatever the draw says. An outage row of the tables (the outage
  taken after the 700 MW dispatch) and the sweep's point with that outage (dispatched with it)
  differ by the re-dispatch only, so they count as the same point;
* every other point is drawn by a hash of its definition (interchange, load model, motor, the
  outages, sorted) and the seed, :func:`set_of`: SHA-256, not a random generator, so a point's set
  does not depend on which other points are listed, on their order, or on the machine; a user's
  ``--points`` file with a point of the default space puts it where the default space does.

The fault sweep is the validation of the nonlinear runs as a whole: no optimizer sees its faults
(the retuning's one fault transient is the paper's fault, cleared by 1-2:1, which the sweep's
default clearings do not repeat).
"""

from __future__ import annotations

import hashlib
import json

from interarea.design.grid.case import LOAD_MODELS, Case, load_case
from interarea.design.procedure.retune import model_set_rows

#: The seed of the split, and the share of the points (not in the model set) drawn into the validation set.
SPLIT_SEED = 14
VALIDATION_FRACTION = 0.5
#: The two sets.
SETS = ("design", "validation")


def _definition(tie_flow_mw: float, mix: tuple, motor: bool, outages) -> tuple:
    return (round(float(tie_flow_mw), 6), mix, bool(motor), tuple(sorted(str(o) for o in outages)))


class Split:
    """The split of one case: :meth:`set_of` a point.

    Parameters
    ----------
    case : Case, optional
        Default: the shipped case.
    seed : int
    validation_fraction : float
        In [0, 1].
    """

    def __init__(self, case: Case | None = None, seed: int = SPLIT_SEED,
                 validation_fraction: float = VALIDATION_FRACTION):
        if not 0.0 <= validation_fraction <= 1.0:
            raise ValueError(f"validation fraction {validation_fraction!r} must lie in [0, 1]")
        self.case = case if case is not None else load_case()
        self.seed = int(seed)
        self.validation_fraction = float(validation_fraction)
        self._mixes = {m: self.case.load_mix(m) for m in (None, *LOAD_MODELS)}
        self.model_set = {_definition(r.tie_flow_mw, self._mixes[r.load_model], r.motor,
                                      [r.outage] if r.outage else [])
                          for r in model_set_rows(case=self.case)}

    def in_model_set(self, point: dict) -> bool:
        """Whether ``point`` is one of the retuning's operating points."""
        return self._key(point) in self.model_set

    def _key(self, point: dict) -> tuple:
        return _definition(point["tie_flow_mw"], self._mixes[point.get("load_model")], point.get("motor", False),
                           point.get("outages") or [])

    def draw(self, point: dict) -> float:
        """The point's uniform draw in [0, 1): SHA-256 of the seed and its definition."""
        blob = json.dumps([self.seed, self._key(point)], separators=(",", ":"))
        return int(hashlib.sha256(blob.encode()).hexdigest()[:16], 16) / 2.0 ** 64

    def set_of(self, point: dict) -> str:
        """``"design"`` or ``"validation"`` (module docstring)."""
        if self.in_model_set(point):
            return "design"
        return "validation" if self.draw(point) < self.validation_fraction else "design"
