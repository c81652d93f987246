"""The class: what a studio shares across students and server processes (no viser here).

- :mod:`.share`: a :class:`Design` as a versioned JSON document, and share codes.
- :mod:`.store`: :class:`ClassStore`, the class directory (SQLite in WAL mode): shared
  designs, students' lesson progress, live presence for the instructor's dashboard, seats.
- :mod:`.names`: students' display names.
- :mod:`.qr`: QR codes of the studio's address (import it where needed: it loads segno).
- :mod:`.cli`: ``robolab class export --csv``.
"""

from .names import default_name as default_name
from .names import sanitise_name as sanitise_name
from .share import Design as Design
from .share import design_from_values as design_from_values
from .share import new_code as new_code
from .share import normalise_code as normalise_code
from .store import ClassStore as ClassStore
from .store import LessonProgress as LessonProgress
from .store import Progress as Progress
from .store import Snapshot as Snapshot
from .store import StoreError as StoreError
