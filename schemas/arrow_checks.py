"""Table-wide checks shared by the pyarrow-backend schemas (``poses``, ``poses_1hz``)."""

from __future__ import annotations

import pyarrow as pa
import pyarrow.compute as pc


def sorted_unique_by_robot_ts(table: pa.Table) -> bool:
    """Rows sorted by ``(robot_id, ts)`` with one row per key (a table of 0 or 1 rows passes)."""
    if table.num_rows < 2:
        return True
    rid, us = table["robot_id"], pc.cast(table["ts"], pa.int64())
    same = pc.equal(rid[1:], rid[:-1])
    later_robot = pc.greater(rid[1:], rid[:-1])
    later_ts = pc.greater(us[1:], us[:-1])
    return bool(pc.all(pc.or_(later_robot, pc.and_(same, later_ts))).as_py())
