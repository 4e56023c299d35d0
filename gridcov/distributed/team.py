"""The robots of a distributed run, all in this process: one agent per robot, called in
turn. :mod:`gridcov.distributed.processes` runs the same agents in processes of their own.
"""

from __future__ import annotations

from .agent import RobotAgent
from .knowledge import KnownDensity, SensedDensity, Sensor


class InProcessTeam:
    """All robots in this process, called one after the other."""

    def __init__(self, specs: list[dict]):
        self.agents = {s["robot_id"]: build_agent(s) for s in specs}

    def phase(self, k: int, t: int, inboxes: dict) -> dict:
        return {i: self.agents[i].phase(k, t, inbox) for i, inbox in inboxes.items()}

    def finish(self) -> dict:
        return {i: a.provenance for i, a in self.agents.items()}

    def close(self) -> None:
        pass


def build_agent(spec: dict) -> RobotAgent:
    grid = spec["grid"]
    if spec["knowledge"] == "known":
        knowledge, sensor = KnownDensity(spec["phi"]), None
    else:
        knowledge = SensedDensity(grid.shape, spec["prior"])
        sensor = Sensor(grid, spec["phi"], spec["sensing_radius"])
    return RobotAgent(spec["robot_id"], spec["position"], grid, knowledge, spec["settings"], sensor=sensor,
                      state=spec.get("state"), record=spec["record"], radius=spec.get("radius"))


__all__ = ["InProcessTeam", "build_agent"]
