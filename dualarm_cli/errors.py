"""The one base error of dualarm and its two kinds.

Library code raises these; only the CLI turns them into exit codes and messages:
an :class:`InputError` exits 2 (bad input or usage), a :class:`NoSolution` exits 1
(valid input, but no placement or plan exists).
"""

from __future__ import annotations


class DualarmError(Exception):
    """Base of every error dualarm raises on purpose."""

    exit_code = 2


class InputError(DualarmError):
    """Bad input: the message names the offending input and what would fix it."""

    exit_code = 2


class NoSolution(DualarmError):
    """Valid input, but the databases hold no feasible answer.

    ``reason`` is the human-readable why, short, reported as the ``"reason"`` field of the
    ``{"status": "no_plan"}`` JSON object; ``details`` (a JSON-ready dict, or None) is the
    structured account behind it, reported as its ``"details"`` field (docs/contract.md).
    """

    exit_code = 1

    def __init__(self, reason: str, details: dict | None = None):
        super().__init__(reason)
        self.reason = reason
        self.details = details

    def to_json(self) -> dict:
        """The ``{"status": "no_plan", "reason": ..., "details": ...}`` answer (``details`` only when known)."""
        return {"status": "no_plan", "reason": self.reason, **({"details": self.details} if self.details else {})}
