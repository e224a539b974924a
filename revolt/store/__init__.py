"""The results database: SQLAlchemy 2.0 models, one-transaction writes, frames for analysis.

``open_store(path_or_url)`` gives a :class:`Store`; see ``docs/ARCHITECTURE.md`` ("Store")
for the API the experiment driver and the analysis use.
"""

from revolt.store.connection import DEFAULT_CONNECT_TIMEOUT, sqlite_file
from revolt.store.lease import DEFAULT_STALE_AFTER, Lease, Owner
from revolt.store.models import APPLICATION, SCHEMA_VERSION
from revolt.store.records import (
    RUN_STATUSES,
    ExperimentRecord,
    RobotRecord,
    RobotRow,
    RunOverview,
    RunRecord,
    robot_id,
)
from revolt.store.store import BEST_BY, DEFAULT_DATABASE, Store, open_store

__all__ = [
    "APPLICATION",
    "BEST_BY",
    "DEFAULT_CONNECT_TIMEOUT",
    "DEFAULT_DATABASE",
    "DEFAULT_STALE_AFTER",
    "RUN_STATUSES",
    "SCHEMA_VERSION",
    "ExperimentRecord",
    "Lease",
    "Owner",
    "RobotRecord",
    "RobotRow",
    "RunOverview",
    "RunRecord",
    "Store",
    "open_store",
    "robot_id",
    "sqlite_file",
]
