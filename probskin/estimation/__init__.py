"""Estimators of thigh and shank poses and knee angles from cluster markers.

- ``local``: each segment fitted rigidly to one calibration's cluster shape (no joint).
- ``lu``: Lu & O'Connor's global optimisation — both segments at once, rigid shapes from one
  calibration, the knee centre coincident in both segments (a spherical knee), segment
  weights 1/ε_k from the rigid fits.
- ``proposed``: Moltedo & Sakka's double-calibration global method — shapes interpolated
  between two postures along one knee angle δ (linear) or four postures over flexion ×
  internal rotation (bilinear), with λ computed from the current pose inside the model and
  the knee centre coincident at its interpolated local positions.

``lu`` and ``proposed`` solve the same CasADi model (:mod:`probskin.estimation.problem`);
Lu's is the special case of a rigid shape.

References
----------
Lu TW, O'Connor JJ (1999). Bone position estimation from skin marker co-ordinates using global
optimisation with joint constraints. J Biomech 32:129-134.
Moltedo M, Sakka S. Improving skin artifacts compensation for knee flexion/extension and knee
internal/external rotation.
"""

from probskin.estimation.estimate import (
    CHUNK,
    HYPEREXTENDED_SHARE,
    MAX_CLUSTER_SCALE,
    MAX_FRAME_RMS_MM,
    METHODS,
    RESIDUAL_FLOOR_M2,
    calibration_list,
    estimate,
    initial_poses,
)
from probskin.estimation.result import EstimateResult

__all__ = ["estimate", "EstimateResult", "METHODS", "calibration_list", "initial_poses"]
