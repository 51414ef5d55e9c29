"""The strategy of a plan: the grasp changes a path of the manipulation graph may make.

``auto`` lets the search choose any grasp changes up to a bound; a forced strategy names them
in order (``handover+place-regrasp``), or names the holding of a plan without a change
(``right``, ``left``, ``both``). The change tokens (docs/contract.md):

- ``handover``: the free hand takes the object at a pose of ``DP`` and the other lets go;
- ``join``: a second hand takes the object (in the air or at a put-down) and both carry on;
- ``leave``: one of two hands lets go;
- ``place-regrasp``: put down on a fixture and taken again by one hand;
- ``both-place-regrasp``: put down and taken again by both hands.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import InputError

HANDOVER, JOIN, LEAVE, PLACE_REGRASP, BOTH_PLACE_REGRASP = (
    "handover", "join", "leave", "place-regrasp", "both-place-regrasp")
CHANGES = (HANDOVER, PLACE_REGRASP, BOTH_PLACE_REGRASP, JOIN, LEAVE)
HOLDINGS = ("right", "left", "both")


@dataclass(frozen=True)
class Strategy:
    """``auto`` (``sequence`` None: any grasp changes up to ``max_changes``) or a forced ``sequence`` of changes.

    A forced plan without a change names its holding in ``holding`` (``right``, ``left``, ``both``).
    """

    sequence: tuple[str, ...] | None
    holding: str | None
    max_changes: int
    excluded: tuple[str, ...] = ()

    @classmethod
    def parse(cls, text: str, max_changes: int) -> Strategy:
        """``auto``, ``right``, ``left``, ``both``, or grasp changes joined by ``+`` (docs/contract.md)."""
        if isinstance(max_changes, bool) or not isinstance(max_changes, int) or max_changes < 0:
            raise InputError(f"--max-grasp-changes {max_changes}: must be a whole number >= 0")
        text = str(text).strip()
        if text == "auto":
            return cls(None, None, max_changes)
        if text in HOLDINGS:
            return cls((), text, 0)
        tokens = tuple(t.strip() for t in text.split("+"))
        bad = [t for t in tokens if t not in CHANGES]
        if bad:
            raise InputError(f"--strategy {text}: {', '.join(repr(t) for t in bad)} is not a grasp change; give auto, "
                             f"one of {', '.join(HOLDINGS)}, or changes joined by + from {', '.join(CHANGES)} "
                             "(e.g. handover+place-regrasp)")
        return cls(tokens, None, len(tokens))

    @property
    def text(self) -> str:
        return "auto" if self.sequence is None else (self.holding or "+".join(self.sequence))

    def allows(self, progress: int, token: str) -> bool:
        """Whether a path after ``progress`` changes may make change ``token`` next."""
        if self.sequence is None:
            return progress < self.max_changes and token not in self.excluded
        return progress < len(self.sequence) and self.sequence[progress] == token

    def may_change(self, progress: int, tokens) -> bool:
        return any(self.allows(progress, t) for t in tokens)

    def pending(self, progress: int, token: str) -> bool:
        """After a hand joined in the air (change ``progress - 1``): whether that change may be ``token``."""
        if self.sequence is None:
            return token not in self.excluded
        return self.sequence[progress - 1] == token

    def done(self, progress: int) -> bool:
        """Whether a path may end after ``progress`` changes."""
        return self.sequence is None or progress == len(self.sequence)

    def joins_only(self, progress: int) -> bool:
        """Whether the changes still to come after ``progress`` are all a second hand joining (a forced sequence)."""
        return self.sequence is not None and progress < len(self.sequence) and \
            all(t == JOIN for t in self.sequence[progress:])
