"""The live design studio (``robolab serve``): viser renders what robolab.core computed.

One :class:`Session` per browser tab (built in ``on_client_connect`` on ``client.gui`` /
``client.scene``); :class:`Studio` is the server. :func:`compute` is the pure step from
panel values to a :class:`Frame`.
"""

from .model import DEFAULTS as DEFAULTS
from .model import Frame as Frame
from .model import compute as compute
from .presets import PRESETS as PRESETS
from .presets import MotorPreset as MotorPreset
from .server import Studio as Studio
from .session import Session as Session
from .worker import CoalescingWorker as CoalescingWorker
