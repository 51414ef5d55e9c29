"""The rest verdict: is an object at a pose, touching the fixtures as :class:`Contact` says, an allowed rest?

The records of the contact model (the touching set and gaps, :class:`Contact`; the verdict,
:class:`Rest`) and the Stability Test on them: a flat support polygon where it decides, else
the friction-cone equilibrium LP (:func:`dualarm_cli.geometry.support.static_equilibrium`).
The touching set itself comes from :class:`dualarm_cli.geometry.contact.Fixtures`. Metres,
kilograms, one frame for all.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from ..params import BAND_TOLERANCE, FRICTION_CONE_EDGES, ContactParams
from .pieces import ROUND_OFF
from .support import STANDARD_GRAVITY, Equilibrium, static_equilibrium, support_margin

_MIN_MARGIN = 1e-6    # m: a centre of mass this close to the edge of a flat support polygon of no area ...
_MIN_AREA = 1e-8      # m^2: ... (less than 0.1 x 0.1 mm: a vertex or an edge) is balanced there, not resting


class Contact(NamedTuple):
    """The object against the fixtures at one pose (the query frame, metres).

    ``gap``: the smallest signed gap to any fixture (negative: the object sinks in by
    ``-gap``; ``inf``: no fixture within reach). ``fixture_gap`` ``(K,)``: the same per
    fixture. The touching set (the points within ``band`` of ``gap``): ``points`` ``(P, 3)``,
    ``normals`` ``(P, 3)`` unit (the direction a fixture can push the object there),
    ``fixture`` ``(P,)`` and ``face`` ``(P,)`` (the fixture and its triangle touched).
    """

    gap: float
    fixture_gap: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    fixture: np.ndarray
    face: np.ndarray


class Rest(NamedTuple):
    """A verdict on a resting object: ``ok``, the ``reason`` when not, the :class:`Contact`, the
    equilibrium LP's result (None when not reached) and the support-polygon ``margin`` (m)."""

    ok: bool
    reason: str
    contact: Contact
    equilibrium: Equilibrium | None
    margin: float


def touches(contact: Contact, params: ContactParams) -> bool:
    """Does the object touch the fixtures: its smallest gap at most ``params.band`` + BAND_TOLERANCE, the
    contract's band rule (a pose written as "0.1 mm above the table" touches with a band of 0.1 mm)?"""
    return contact.gap <= params.band + BAND_TOLERANCE


def rest_verdict(contact: Contact, names: Sequence[str], T_frame_object: np.ndarray, com_object: np.ndarray,
                 mass: float, params: ContactParams, must_rest: bool, gravity: np.ndarray, exact_depth: bool,
                 forces: bool) -> Rest:
    """The verdict of :meth:`dualarm_cli.geometry.contact.Fixtures.judge` on ``contact``, the object at
    ``T_frame_object`` (4, 4) against the fixtures ``names`` (see there for the arguments)."""
    if contact.gap < -params.sink_allowance:
        k = int(np.argmin(contact.fixture_gap))
        depth = f"{-contact.fixture_gap[k] * 1000:.2f} mm" if exact_depth else "more"
        return Rest(False, f"sinks {depth} into fixture {names[k]} (more than "
                    f"the {params.sink_allowance * 1000:g} mm sink allowance)", contact, None, -np.inf)
    if not must_rest:
        return Rest(True, "", contact, None, np.nan)
    if not touches(contact, params):
        where = "no fixture" if not np.isfinite(contact.gap) else \
            f"fixture {names[int(np.argmin(contact.fixture_gap))]}"
        return Rest(False, f"does not touch the fixtures (it hovers {contact.gap * 1000:.2f} mm above {where}, "
                    f"more than the {params.band * 1000:g} mm touching band)", contact, None, -np.inf)
    com = T_frame_object[:3, :3] @ np.asarray(com_object, dtype=float) + T_frame_object[:3, 3]
    gravity = np.asarray(gravity, dtype=float)
    polygon = support_margin(contact.points, com, gravity)
    margin = polygon.margin
    height = contact.points @ -gravity
    balanced = margin < _MIN_MARGIN and _area(polygon.polygon) < _MIN_AREA
    if ((margin < -ROUND_OFF or balanced) and np.all(contact.normals @ -gravity > 0.0)
            and len(height) and np.ptp(height) <= params.band + ROUND_OFF):
        # every contact pushes up and all lie at one height: equilibrium needs the centre of mass over
        # their polygon (the LP would say the same, slower); a part balanced on one vertex or one edge
        # (a polygon of no area, the centre of mass on it) topples
        return Rest(False, _unstable(contact, params), contact, None, margin)
    if not forces and margin > ROUND_OFF and len(height):
        # the inscribed cone of a pyramid of `edges` generators n + mu t_k: half-angle atan(mu cos(pi / edges))
        cone = np.cos(np.arctan(params.friction * np.cos(np.pi / FRICTION_CONE_EDGES)))
        if np.all(contact.normals @ -gravity > cone + ROUND_OFF):
            return Rest(True, "", contact, None, margin)
    eq = static_equilibrium(contact.points, contact.normals, com, mass, params.friction, FRICTION_CONE_EDGES,
                            gravity=STANDARD_GRAVITY * gravity, force_cap=params.force_cap)
    if not eq.feasible:
        return Rest(False, _unstable(contact, params), contact, eq, margin)
    return Rest(True, "", contact, eq, margin)


def _unstable(contact: Contact, params: ContactParams) -> str:
    return (f"does not rest stably: it touches the fixtures at {len(contact.points)} points (within "
            f"{params.band * 1000:g} mm of its lowest) and no contact forces inside the friction cones "
            f"(mu {params.friction:g}) balance gravity")


def _area(polygon: np.ndarray) -> float:
    """Area (m^2) of a counter-clockwise polygon ``(H, 2)`` (0 for fewer than 3 corners)."""
    if len(polygon) < 3:
        return 0.0
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))

