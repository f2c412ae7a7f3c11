"""Former home of the discovery loop, now the package :mod:`trms_id.discovery` (one module per concept).

Kept so that existing imports (``trms_id.analysis.bench``, notebooks) keep working; new code imports
from :mod:`trms_id.discovery`.
"""

from ..discovery import *  # noqa: F401,F403 - re-export of the public API
from ..discovery import __all__  # noqa: F401
from ..discovery.ranking import force_target as _target, weak_blocks as _blocks  # noqa: F401
