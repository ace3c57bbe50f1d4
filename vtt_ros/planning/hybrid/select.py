"""Selection without a latched veto: the best admissible proposal wins; a stop only when none is admissible.

Nothing carries over between frames except the previous plan as one more proposal, so a stopped car starts
again on the first frame where a driving proposal is admissible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vtt_ros.planning.hybrid.proposals import ProposalSet
from vtt_ros.planning.hybrid.scorer import MULTIPLICATIVE, Scores

TERM_REASONS = {"no_at_fault_collision": "collision", "drivable_area": "off-road",
                "driving_direction": "wrong way", "red_light": "red light"}


@dataclass
class Selection:
    """The chosen proposal: ``index``; ``fallback`` when no proposal was admissible (a stop replaced the plan);
    ``reason`` says why the chosen plan ends standing (None when it keeps driving)."""

    index: int
    fallback: bool
    reason: str | None


def select(scores: Scores, proposals: ProposalSet, stopped_mps: float = 0.5) -> Selection:
    """Pick the proposal to publish (ties: the earliest proposal, so the order of generation decides)."""
    if scores.admissible.any():
        total = np.where(scores.admissible, scores.total, -np.inf)
        index = int(np.argmax(total))
        final_v = float(proposals.trajectories[index, -1, 3])
        reason = None if final_v >= stopped_mps else f"stopping for {proposals.limiters[index]} " \
                                                     f"({proposals.labels[index]})"
        return Selection(index, False, reason)
    stops = [k for k, kind in enumerate(proposals.kinds) if kind == "stop"]
    if not stops:
        return Selection(int(np.argmax(scores.total)), True, "no admissible proposal: " + _failures(scores))
    # the stop that collides least (no collision first), then the better weighted score
    key = [(scores.terms["no_at_fault_collision"][k], scores.total[k], -k) for k in stops]
    index = stops[max(range(len(stops)), key=lambda i: key[i])]
    return Selection(index, True, "no admissible proposal: " + _failures(scores))


def _failures(scores: Scores) -> str:
    """'collision 12/48, off-road 3/48' for the multiplicative terms that rejected proposals."""
    n = len(scores.total)
    parts = [f"{TERM_REASONS[name]} {int(np.sum(scores.terms[name] <= 0.0))}/{n}" for name in MULTIPLICATIVE
             if np.any(scores.terms[name] <= 0.0)]
    return ", ".join(parts) if parts else "none"
