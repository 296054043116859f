"""The task registry (docs/tasks.md): every task a study or an evolution runs.

>>> from lmorph import tasks
>>> "closed_loop" in tasks.names()
True
>>> tasks.make("closed_loop", trajectory={"kind": "figure-eight"}).kind
'closed_loop'
"""

from lmorph.tasks.registry import (
    ENTRY_POINT_GROUP,
    MetricSpec,
    Task,
    TaskConfig,
    TaskContext,
    TaskInstance,
    TaskName,
    TaskUnavailable,
    get,
    make,
    names,
    register,
    reload_entry_points,
    tasks,
    unregister,
)

__all__ = [
    "ENTRY_POINT_GROUP",
    "MetricSpec",
    "Task",
    "TaskConfig",
    "TaskContext",
    "TaskInstance",
    "TaskName",
    "TaskUnavailable",
    "get",
    "make",
    "names",
    "register",
    "reload_entry_points",
    "tasks",
    "unregister",
]
