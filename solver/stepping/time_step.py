"""Adaptive time stepping: a step-size controller for the scheme's implicit Euler steps.

The estimate is Milne's device for backward Euler: the explicit linear extrapolation
u_pred = u^(m-1) + tau_m (u^(m-1) - u^(m-2)) / tau_(m-1) is first order too, and for a
smooth solution

    u^m - u_pred ~ (tau_m (tau_m + tau_(m-1)) / 2) u'',

while the local error of the implicit Euler step is ~ (tau_m^2 / 2) u''. So

    err_m = tau_m / (tau_m + tau_(m-1)) * || u^m - u_pred ||,

for each of u = V and u = v, with || . || the mass-lumped L2 norm on the surface. Each
is compared with tolerance * max(||u^m||, floor_fraction * max_k ||u^k||): relative to
that velocity's size (so a small normal velocity under a large rotation is still
controlled), with a floor of a tenth of its largest size so far, so that a velocity
passing through zero or dying out does not force tiny steps. The
larger ratio r_m = err_m / scale sets the next step,
tau_(m+1) = tau_m * clip(0.9 r_m^(-1/2), 0.5, 2), within [tau_min, tau_max]. Steps are
not rejected (the mesh has already moved explicitly):
the controller keeps the error per step near the tolerance by choosing the next one.
"""

from __future__ import annotations

import dataclasses
import math

SAFETY = 0.9
MAX_GROWTH, MAX_SHRINK = 2.0, 0.5
FLOOR_FRACTION = 0.1


@dataclasses.dataclass
class StepSizeController:
    """Chooses tau_(m+1) from the last three states of each velocity (module docstring)."""

    tolerance: float
    tau_min: float
    tau_max: float
    last_error: float = math.nan   # the larger err_m / scale: 1 is on target
    _peaks: list | None = None
    _previous: list | None = None         # u^(m-1) per component
    _previous_tau: float | None = None    # the step that produced u^(m-1)
    _before: list | None = None           # u^(m-2) per component

    def start(self, components: list) -> None:
        """Begin (or, after a restart, begin again) the history at these states."""
        self._previous = [u.copy() for u in components]
        self._previous_tau, self._before = None, None
        self._peaks = self._peaks or [0.0] * len(components)

    def history(self) -> dict:
        """What the next choice depends on (a restart's state.npz keeps it)."""
        return {"peaks": list(self._peaks or []), "previous_tau": self._previous_tau,
                "previous": self._previous, "before": self._before}

    def restore_history(self, history: dict) -> None:
        """Continue from history() of the run that wrote a state (arrays are copied)."""
        copy = lambda states: None if states is None else [u.copy() for u in states]  # noqa: E731
        self._peaks = history["peaks"] or self._peaks
        previous_tau = history["previous_tau"]
        unset = previous_tau is None or math.isnan(previous_tau)
        self._previous_tau = None if unset else previous_tau
        self._previous, self._before = copy(history["previous"]), copy(history["before"])

    def next_step(self, components: list, tau: float, norm) -> float:
        """Record the components of u^m (computed with step tau); return the next step.

        norm: the surface L2 norm of one component's vertex array.
        """
        sizes = [norm(u) for u in components]
        self._peaks = [max(peak, size) for peak, size in zip(self._peaks, sizes)]
        next_tau = tau
        if self._previous_tau is not None and self._before is not None:
            previous_tau = self._previous_tau
            ratios = []
            for u, previous, before, size, peak in zip(components, self._previous,
                                                       self._before, sizes, self._peaks):
                predicted = previous + tau / previous_tau * (previous - before)
                error = tau / (tau + previous_tau) * norm(u - predicted)
                scale = self.tolerance * max(size, FLOOR_FRACTION * peak)
                if scale > 0:
                    ratios.append(error / scale)
            self.last_error = max(ratios) if ratios else 0.0
            factor = (MAX_GROWTH if self.last_error == 0
                      else SAFETY / math.sqrt(self.last_error))
            next_tau = tau * min(MAX_GROWTH, max(MAX_SHRINK, factor))
        self._before = self._previous
        self._previous, self._previous_tau = [u.copy() for u in components], tau
        return min(self.tau_max, max(self.tau_min, next_tau))
