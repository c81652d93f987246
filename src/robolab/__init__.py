"""robolab: interactive robot joint control, after handbook chapter 176 (with its errata fixed).

The public API: build a :class:`Motor` (or a :class:`Plant`), state a :class:`Spec`,
:func:`design` the :class:`Gains`, and :func:`analyze` the loop.
"""

from .core.analysis import Analysis as Analysis
from .core.analysis import Asymptotes as Asymptotes
from .core.analysis import Disturbance as Disturbance
from .core.analysis import Locus as Locus
from .core.analysis import StepMetrics as StepMetrics
from .core.analysis import Voltage as Voltage
from .core.analysis import analyze as analyze
from .core.design import CONTROLLERS as CONTROLLERS
from .core.design import Gains as Gains
from .core.design import design as design
from .core.motor import Motor as Motor
from .core.motor import Plant as Plant
from .core.specs import Spec as Spec
from .errors import AnalysisError as AnalysisError
from .errors import DesignError as DesignError
from .errors import ParameterError as ParameterError
from .errors import RobolabError as RobolabError
from .errors import RobotError as RobotError
from .errors import SimulationError as SimulationError

__version__ = "0.1.0"
