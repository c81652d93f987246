"""The live design studio (``robolab serve``): viser renders what robolab.core computed.

One :class:`Session` per browser tab (built in ``on_client_connect`` on ``client.gui`` /
``client.scene``) composes the panes of :mod:`robolab.app.panes`; :class:`Studio` is the
server. :func:`compute` is the pure step from the inputs to a :class:`Frame`; for robots with
two or more joints :func:`compute_arm` gives its :class:`ArmFrame` (plan and preview of the
arm controllers of sections 176.4-176.6), and each session's :class:`ArmRunner` animates the
live simulation. ARCHITECTURE.md (top of the repository) draws the rooms.
"""

from . import viser_cast as _viser_cast
from .arm_plan import ARM_DEFAULTS as ARM_DEFAULTS
from .arm_plan import ArmFrame as ArmFrame
from .arm_plan import ArmPlan as ArmPlan
from .arm_plan import build_reference as build_reference
from .arm_preview import compute_arm as compute_arm
from .arm_runner import ArmRunner as ArmRunner
from .model import DEFAULTS as DEFAULTS
from .model import Frame as Frame
from .model import compute as compute
from .presets import PRESETS as PRESETS
from .presets import MotorPreset as MotorPreset
from .server import Studio as Studio
from .session import Session as Session
from .worker import CoalescingWorker as CoalescingWorker

# Before any handle exists (they are made at run time, never at import): viser's property
# cast without its per-call typing work (robolab.app.viser_cast says why and what was checked).
_viser_cast.install()
