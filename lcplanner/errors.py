"""Exceptions of the planning library."""


class InfeasibleManeuver(ValueError):
    """A formula has no physical answer for the given inputs (for example eq. 9 with
    ``vt + vi <= 2 vB`` or ``Dr <= Ds``)."""


class BoundaryValueError(ValueError):
    """The boundary conditions do not determine a unique polynomial."""
