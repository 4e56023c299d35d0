"""Distributed coverage: robots that know only what their neighbours tell them.

``gridcov.distributed.run(grid, start, ...)`` runs the paper's Algorithm 1 inside its
Algorithm 2 with one :class:`RobotAgent` per robot, exchanging bytes over a simulated
radio (:class:`Medium`: range, line of sight, delay, loss), in this process or with every
robot in its own operating-system process (``processes=True``). With a range that reaches
every Voronoi neighbour, cells and trajectories equal those of :func:`gridcov.lloyd` to
the bit; see ``gridcov/distributed/agent.py`` for why.
"""

from .agent import AgentSettings, RobotAgent
from .knowledge import KnownDensity, SensedDensity, Sensor
from .medium import LINKS, Delivery, Medium
from .messages import Message, Region
from .processes import RobotLost
from .runner import KNOWLEDGE, DistributedRun, run, verify_provenance

__all__ = ["run", "DistributedRun", "RobotLost", "verify_provenance", "RobotAgent", "AgentSettings", "Medium",
           "Delivery", "Message", "Region", "KnownDensity", "SensedDensity", "Sensor", "LINKS", "KNOWLEDGE"]
