"""The contact parameters that travel with a placement and a plan (docs/contract.md, "Contact parameters").

``{"friction": MU, "sink_allowance": M, "band": M}``: the Coulomb coefficient at the
contacts, how deep (m) a resting object may sink into its support, and the touching set's
band (m). One rule, their ranges in :data:`~dualarm_cli.params.RANGES` (the ones ``--params``
is checked with), for every input that carries them: plan-place's and check's flags, a
placement line's and a plan's ``"contact_params"`` (``dualarm check`` states the same limits
in its own reader).
"""

from __future__ import annotations

from typing import Any

from ..errors import InputError
from ..params import RANGES, ContactParams
from .fields import is_finite_number

CONTACT_KEYS = ("friction", "sink_allowance", "band")


def check_contact(params: ContactParams, what: str) -> ContactParams:
    """``params`` if each of friction, sink_allowance and band is a finite number within its range
    (:data:`~dualarm_cli.params.RANGES`), else :class:`InputError` naming ``what`` (the input they came from)."""
    for name in CONTACT_KEYS:
        value, limits = getattr(params, name), RANGES[ContactParams][name]
        if not (is_finite_number(value) and limits.holds(value)):
            raise InputError(f"{what}: {name} {value!r} must be a number {limits}{' (m)' if name != 'friction' else ''}")
    return params


def contact_to_json(params: ContactParams) -> dict:
    """The record that travels with a placement and a plan: ``{"friction", "sink_allowance", "band"}``."""
    return {"friction": params.friction, "sink_allowance": params.sink_allowance, "band": params.band}


def contact_from_json(obj: Any, where: str) -> ContactParams:
    """The :class:`~dualarm_cli.params.ContactParams` of a ``"contact_params"`` object: exactly the three keys,
    each within its range (:func:`check_contact`); the other fields keep their defaults."""
    if not isinstance(obj, dict):
        raise InputError(f"{where}: contact_params must be a JSON object with {', '.join(CONTACT_KEYS)}")
    unknown = sorted(set(obj) - set(CONTACT_KEYS))
    missing = [k for k in CONTACT_KEYS if k not in obj]
    if unknown or missing:
        raise InputError(f"{where}: contact_params needs exactly {', '.join(CONTACT_KEYS)}"
                         + (f"; unknown {', '.join(unknown)}" if unknown else "")
                         + (f"; missing {', '.join(missing)}" if missing else ""))
    for key in CONTACT_KEYS:
        if not is_finite_number(obj[key]):
            raise InputError(f"{where}: contact_params.{key} must be a finite number, got {obj[key]!r}")
    return check_contact(ContactParams(**{key: float(obj[key]) for key in CONTACT_KEYS}), f"{where}: contact_params")
