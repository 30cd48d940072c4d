"""Teleoperated motion control of TURBot (seed ch. 5.2 and ch. 7).

* :mod:`.sheath` - sheath cases I-IV and the constrained-segment rule (Fig. 5.7);
* :mod:`.resolved_rates` - resolved rates on the reduced 5-DoF task with the sheath cases
  and joint-limit weighting (Eq. 5.19-5.30);
* :mod:`.occlusion` - minimal visual-occlusion resolver and VOI (ch. 7);
* :mod:`.telemanipulation` - eye-to-hand mapping (Algorithm 3) and re-initialisation
  (Algorithm 4);
* :mod:`.sources`, :mod:`.udp_master` - master/camera sources (scripted, UDP at 125 Hz);
* :mod:`.teleop` - the loop against a two-method unit interface.
"""

from .occlusion import (
    Endoscope,
    MinimalOcclusionResolver,
    OcclusionParams,
    visual_occlusion_index,
)
from .resolved_rates import (
    ConfigLimits,
    ControlParams,
    RateLimits,
    ResolvedRateController,
    SpeedProfile,
    StepResult,
    desired_twist,
)
from .sheath import SheathCase, constrained_segments, segment_boundaries, sheath_case
from .sources import (
    CameraSource,
    FixedCamera,
    MasterSample,
    MasterSource,
    ScriptedMaster,
    TrackedCamera,
)
from .telemanipulation import C_R_MB, EyeToHandMapper, camera_rotation
from .teleop import IdealUnit, TeleopLoop, TeleopStep, Unit
from .udp_master import UdpMasterSource, pack_master_packet, parse_master_packet

__all__ = [
    "C_R_MB",
    "CameraSource",
    "ConfigLimits",
    "ControlParams",
    "Endoscope",
    "EyeToHandMapper",
    "FixedCamera",
    "IdealUnit",
    "MasterSample",
    "MasterSource",
    "MinimalOcclusionResolver",
    "OcclusionParams",
    "RateLimits",
    "ResolvedRateController",
    "ScriptedMaster",
    "SheathCase",
    "SpeedProfile",
    "StepResult",
    "TeleopLoop",
    "TeleopStep",
    "TrackedCamera",
    "UdpMasterSource",
    "Unit",
    "camera_rotation",
    "constrained_segments",
    "desired_twist",
    "pack_master_packet",
    "parse_master_packet",
    "segment_boundaries",
    "sheath_case",
    "visual_occlusion_index",
]
