"""Robot programs: many moves, the cell's slack, any executor.

* :mod:`.parse`: the program CSV, checked row by row;
* :mod:`.worker`: the robot spec, a move task, what a worker runs;
* :mod:`.engine`: the local spawn pool, Dask, retries;
* :mod:`.journal`: ``--out`` JSON Lines and resume;
* :mod:`.slack`: energy-versus-duration curves shared out, holding power;
* :mod:`.progress`: tqdm or plain lines;
* :mod:`.run`: :func:`optimize_program` and :class:`ProgramResult`;
* :mod:`.outputs`: the program's trajectory as CSV.
"""

from .engine import InlineExecutor, dask_executor, local_pool, usable_cores
from .parse import Program, ProgramError, read_program
from .run import ProgramResult, optimize_program
from .slack import FACTORS, holding_power
from .worker import MoveTask, RobotSpec

__all__ = [
    "FACTORS",
    "InlineExecutor",
    "MoveTask",
    "Program",
    "ProgramError",
    "ProgramResult",
    "RobotSpec",
    "dask_executor",
    "holding_power",
    "local_pool",
    "optimize_program",
    "read_program",
    "usable_cores",
]
