"""The size of a simulated subject's rigid artefact, drawn from the fitted discrepancy prior.

Both simulator families (:mod:`probskin.simulate.sta`, :mod:`probskin.simulate.modal`) multiply
the rigid part of each segment's artefact (the cluster's rotation and translation on the bone)
by a per-subject amplitude

    a_k = m_k · exp(s · z_k),   z_k ~ N(0, 1), one per segment k (thigh, shank),

where ``s`` is the spread of amplitudes between trials that the discrepancy prior was fitted with
(:attr:`probskin.inference.discrepancy.DiscrepancyPrior.amplitude_sd`, read when a subject is
drawn) and ``m_k`` a constant of the family, chosen so that the family's calibration mismatch is
what the fitted prior predicts (``benchmarks/bench_sim_artefact.py`` measures it and prints the
``m_k`` that would make it so). The draw comes from a child of the subject's generator
(:meth:`numpy.random.Generator.spawn`), so every other parameter of the subject, and every
recording drawn from the same generator afterwards, is what it would be without it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from probskin.conventions import SEGMENTS
from probskin.errors import InputError
from probskin.frozen import FrozenDict


@dataclass(frozen=True)
class RigidAmplitude:
    """A subject's artefact amplitude per segment, ``a_k = m_k exp(s z_k)``.

    Attributes
    ----------
    scale : Mapping[str, float]
        ``m_k`` per segment (``"thigh"``, ``"shank"``): the family's constant, the amplitude's
        geometric mean over subjects.
    log_sd : float
        ``s``, the SD of ``log a_k`` over subjects.
    z : Mapping[str, float]
        The subject's standard-normal draw per segment.
    """

    scale: Mapping[str, float]
    log_sd: float
    z: Mapping[str, float]

    def __post_init__(self):
        for name in ("scale", "z"):
            value = getattr(self, name)
            if set(value) != set(SEGMENTS):
                raise InputError(f"Expected {name} for the thigh and the shank, got {sorted(value)}.")
            object.__setattr__(self, name, FrozenDict({seg: float(value[seg]) for seg in SEGMENTS}))
        object.__setattr__(self, "log_sd", float(self.log_sd))

    @classmethod
    def draw(cls, rng: np.random.Generator, scale: Mapping[str, float]) -> "RigidAmplitude":
        """Draw a subject's amplitudes with the fitted prior's spread, from a child of ``rng``.

        Parameters
        ----------
        rng : numpy Generator
            The subject's generator; only its seed sequence's count of children changes.
        scale : Mapping[str, float]
            The family's ``m_k``.
        """
        from probskin.inference.discrepancy.prior import DiscrepancyPrior  # the fitted prior, as it is now

        (child,) = rng.spawn(1)
        z = child.standard_normal(len(SEGMENTS))
        return cls(scale, DiscrepancyPrior().amplitude_sd, dict(zip(SEGMENTS, z, strict=True)))

    def __getitem__(self, segment: str) -> float:
        """``a_k`` of a segment."""
        return self.scale[segment] * float(np.exp(self.log_sd * self.z[segment]))

    def rescaled(self, scale: Mapping[str, float]) -> "RigidAmplitude":
        """The same subject's draw with other constants ``m_k`` (what the benchmark tunes)."""
        return RigidAmplitude(scale, self.log_sd, self.z)

    def to_dict(self) -> dict:
        """JSON-ready: the amplitude per segment and what it was made of."""
        return {"amplitude": {seg: self[seg] for seg in SEGMENTS}, "scale": dict(self.scale),
                "log_sd": self.log_sd, "z": dict(self.z)}


__all__ = ["RigidAmplitude"]
