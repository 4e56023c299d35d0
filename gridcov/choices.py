"""The names each option accepts, defined once for the library, scenario files and the CLI,
and the words for how a run stopped.

Plain tuples with no numerical import: the scenario parser and the CLI read them without
loading the kernels.
"""

#: How cells and distances are computed (:func:`gridcov.geodesic_voronoi`).
METHODS = ("dijkstra", "fmm", "anyangle")
#: The method every entry point uses when none is given: the exact any-angle distance
#: (to rounding; 0.0 % error against the exact geodesic, where grid Dijkstra is off by
#: up to 68 % behind corners and fast marching up to 38 %, benchmarks/results/accuracy.md).
#: One default across the library, so a partition, a Lloyd run, its distributed twin and a
#: deployment agree unless a method is named. Pass method="dijkstra" for the grid metric
#: (faster on corner-dense maps, and the one the detection objective runs on).
DEFAULT_METHOD = "anyangle"
#: How a robot's goal is taken from its cell (:class:`gridcov.Coverage`).
CENTROID_LAWS = ("projected", "geodesic")
#: Start modes (:func:`gridcov.start_positions`); a start may also be listed positions.
START_MODES = ("random", "corner", "farthest", "kmeans++")
#: The start modes that seed geodesically (:mod:`gridcov.starts`).
SEEDING_MODES = ("farthest", "kmeans++")
#: Detection falloffs (:class:`gridcov.Sensing`).
FALLOFFS = ("exponential", "linear", "none")
#: What the coverage controller optimises (:class:`gridcov.Coverage`): the locational
#: cost H (Lloyd's algorithm) or the paper's detection value (see gridcov.detection).
COVERAGE_OBJECTIVES = ("locational", "detection")
#: What goal assignment minimises (:func:`gridcov.assign_goals`).
OBJECTIVES = ("total", "longest")
#: Weighted cell kinds (:func:`gridcov.geodesic_voronoi` ``kind=``).
CELL_KINDS = ("power", "multiplicative")
#: Feed-forward terms for a moving density (:class:`gridcov.Coverage`).
FEEDFORWARDS = ("tvd-d1", "dcdt")
#: What a moving Gaussian does at its path's end (:class:`gridcov.moving.MovingGaussians`).
PATH_MODES = ("stop", "loop", "bounce")
#: Why a run stopped (:class:`gridcov.stepping.StopRule`), said in words by :func:`stop_words`.
STOP_REASONS = ("settled", "cycle", "steps")


def stop_words(reason: str, steps: int, *, converged_step=None, cycle=None, limit=None) -> str:
    """How a run ended, in the words of titles and the command line's last line:
    "settled at step N", "in a cycle of period P from step N", "stopped at the step limit
    N", or "stopped after N steps" when it ended before its ``limit`` (interrupted)."""
    if reason == "settled":
        return f"settled at step {converged_step}"
    if reason == "cycle":
        return f"in a cycle of period {cycle[1]} from step {cycle[0]}"
    if limit is not None and steps < limit:
        return f"stopped after {steps} steps"
    return f"stopped at the step limit {steps}"


def method_for(method, objective="locational", distributed_radius=None):
    """The method a run uses: ``method`` as named, or where it is None the default, which
    is "dijkstra" for what exists on Dijkstra cells only (the detection objective, and
    range-limited cells of the distributed controller; naming another method for them is
    an error) and :data:`DEFAULT_METHOD` otherwise."""
    if method is not None:
        return method
    if objective == "detection" or distributed_radius is not None:
        return "dijkstra"
    return DEFAULT_METHOD


__all__ = ["METHODS", "DEFAULT_METHOD", "method_for", "CENTROID_LAWS", "START_MODES", "SEEDING_MODES", "FALLOFFS",
           "OBJECTIVES", "STOP_REASONS", "stop_words", "CELL_KINDS", "FEEDFORWARDS", "PATH_MODES", "COVERAGE_OBJECTIVES"]
