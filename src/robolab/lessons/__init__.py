"""Guided lessons: Markdown files with studio settings, safe checks and typeset math per step."""

from .checks import Check as Check
from .checks import CheckError as CheckError
from .checks import compile_check as compile_check
from .context import NAMES as NAMES
from .context import namespace as namespace
from .loader import LessonError as LessonError
from .loader import default_lesson_dir as default_lesson_dir
from .loader import find_lesson as find_lesson
from .loader import load_lesson as load_lesson
from .loader import load_lessons as load_lessons
from .loader import load_lessons_report as load_lessons_report
from .mathml import Rendered as Rendered
from .mathml import render_math as render_math
from .mathml import tex_to_mathml as tex_to_mathml
from .model import SETTABLE as SETTABLE
from .model import Lesson as Lesson
from .model import Step as Step
from .problems import LessonProblem as LessonProblem
from .problems import LessonReport as LessonReport
