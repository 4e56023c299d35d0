"""``gridcov run MAP|SCENARIO``: run coverage and write a folder of pictures, animation and data."""

from __future__ import annotations

from pathlib import Path

import click

from ..choices import CENTROID_LAWS, COVERAGE_OBJECTIVES, METHODS, START_MODES
from ..errors import MapFileError
from ..runner import RunInterrupted, open_folder, output_dir, read_summary, resume_run, run_scenario
from ..runner.folder import map_name
from ..scenario import OUTPUT_SECTION, UNLIMITED, Scenario, load_scenario
from ..choices import stop_words
from .options import (ProgressLine, checked, map_options, overwrite_option, parse_times, quiet_option,
                      run_with_progress)
from .partition import read_sites

# option name -> scenario key it overrides
OVERRIDES = {
    "resolution": "map.resolution", "unknown": "map.unknown", "negate": "map.negate",
    "largest_component": "map.largest_component", "inflate": "map.inflate", "robots": "robots.count",
    "start": "robots.start", "seed": "robots.seed", "snap": "robots.snap", "method": "motion.method",
    "centroid": "motion.centroid", "max_speed": "motion.max_speed", "dt": "motion.dt",
    "iterations": "motion.iterations", "tol": "motion.tol", "sensing_radius": "sensing.radius",
    "snapshots": "output.snapshots", "animation": "output.animation", "fps": "output.fps", "dpi": "output.dpi",
    "numbers": "output.numbers", "radius": "robots.radius", "objective": "motion.objective",
}


def _max_speed(ctx, param, value):
    """A number, or "unlimited" kept as the word (None would mean: not given)."""
    if value is None or value == UNLIMITED:
        return value
    try:
        number = float(value)
    except ValueError:
        number = value
    return checked("motion", "max_speed")(ctx, param, number)


def _density(ctx, param, value):
    if value is None:
        return None
    if value == "uniform":
        return {"kind": "uniform"}
    if not Path(value).is_file():
        raise click.BadParameter(f"expected \"uniform\" or an image file, got {value!r} (no such file)",
                                 ctx=ctx, param=param)
    return {"kind": "image", "image": str(Path(value).resolve()), "resize": "aspect"}


def _starts(ctx, param, value):
    """--starts FILE: the robots' start positions, read as gridcov partition reads --sites."""
    return None if value is None else [list(map(float, xy)) for xy in read_sites(value)]


@click.command()
@click.argument("source", metavar="MAP|SCENARIO", required=False, type=click.Path(dir_okay=False))
@click.option("--out", "-o", "out", type=click.Path(file_okay=False),
              help="Output folder (default: [output] dir of the scenario, else runs/NAME).")
@overwrite_option
@click.option("--resume", is_flag=True, help="Continue the partial run in the output folder.")
@quiet_option
@click.option("--robots", "-n", type=int, callback=checked("robots", "count"),
              help="Number of robots (default 16).")
@click.option("--start", type=click.Choice(START_MODES), default=None, help="Start mode (default random).")
@click.option("--starts", "starts_file", callback=_starts, type=click.Path(dir_okay=False), metavar="FILE",
              help="Start positions: a CSV with columns x,y or a JSON list of [x, y], in metres "
                   "(as gridcov partition --sites); the team is as large as the list.")
@click.option("--snap", is_flag=True, default=None, help="Move --starts positions on obstacles to free cells.")
@click.option("--seed", type=int, callback=checked("robots", "seed"), help="Seed of the random start (default 0).")
@click.option("--method", type=click.Choice(METHODS), default=None,
              help="Geodesic distances: exact any-angle (default: the true geodesic, to rounding), "
                   "exact grid Dijkstra (faster on corner-dense maps; the default with --objective detection, "
                   "which runs on it only), or fast marching.")
@click.option("--centroid", type=click.Choice(CENTROID_LAWS), default=None,
              help="Goal law (default projected).")
@click.option("--max-speed", callback=_max_speed, metavar="M/S",
              help='Metres per second, or "unlimited" to jump to the goal (default 1).')
@click.option("--dt", type=float, callback=checked("motion", "dt"), help="Seconds per step (default 1).")
@click.option("--iterations", type=int, callback=checked("motion", "iterations"),
              help="Most steps (default 300).")
@click.option("--tol", type=float, callback=checked("motion", "tol"),
              help="Settled when no robot moves more than this, metres (default 0.2 of a cell).")
@click.option("--radius", type=float, callback=checked("robots", "radius"), metavar="M",
              help="Range-limited cells: each robot covers only what lies within M metres of it "
                   "(default: no limit).")
@click.option("--objective", type=click.Choice(COVERAGE_OBJECTIVES), default=None,
              help="What the robots optimise: the locational cost (Lloyd, default) or the detection value "
                   "of the scenario's [sensing] model.")
@click.option("--density", callback=_density, metavar="uniform|IMAGE",
              help="Uniform, or an image over the map's extent with the map's aspect ratio (brighter is "
                   "denser); Gaussians in a scenario.")
@click.option("--density-resize", is_flag=True, help="Stretch a --density image of another aspect ratio onto the map.")
@click.option("--sensing-radius", type=float, callback=checked("sensing", "radius"), metavar="M",
              help="Report the detection value and the fraction of the density within M metres of its robot.")
@click.option("--snapshots", callback=parse_times, metavar="T1,T2,...",
              help="Also draw the partition at these times in seconds, e.g. 3,6,15,30.")
@click.option("--animation/--no-animation", default=None, help="Write the GIF (and MP4) (default on).")
@click.option("--fps", type=float, callback=checked("output", "fps"), help="Animation frames per second (default 10).")
@click.option("--dpi", type=int, callback=checked("output", "dpi"), help="Resolution of the stills (default 150).")
@click.option("--numbers/--no-numbers", default=None,
              help="Robot numbers (positions.csv's robot column) on the pictures (default: up to 40 robots).")
@click.option("--deploy", is_flag=True, default=None,
              help="Instead of Lloyd's steps: find a near-optimal deployment (gridcov.deploy), assign the "
                   "robots to it and drive them there at --max-speed.")
@click.option("--assign", type=click.Choice(("total", "longest")), default=None,
              help="With --deploy: minimise the total travel (default) or the longest single trip.")
@click.option("--waypoints", is_flag=True, default=False,
              help="Also write waypoints/ROBOT.yaml per robot: its final goal as a Nav2 FollowWaypoints "
                   "goal (PoseStamped list, frame map).")
@click.option("--waypoint-spacing", type=float, default=None, metavar="M",
              help="With --waypoints: first the robot's trajectory, a waypoint every M metres of path.")
@click.option("--largest-component/--all-components", default=None,
              help="Keep only the largest free component of the map (default) or all of it.")
@click.option("--inflate", type=float, callback=checked("map", "inflate"), metavar="METRES",
              help="Grow obstacles by the robot's radius: no cell closer than METRES to a wall (default 0).")
@map_options
@click.pass_context
def run(ctx, source, out, overwrite, resume, quiet, density, density_resize, starts_file, waypoints,
        waypoint_spacing, **options):
    """Run coverage on MAP (a map file) or SCENARIO (a .toml file) and write a folder with
    the final partition, snapshots, an animation, a cost plot, positions, labels and
    summary.json. Options override the scenario file.

    Defaults for a bare map: 16 robots from a random start (seed 0), uniform density,
    exact any-angle cells, projected centroids, 1 m/s, 1 s steps, at most 300 steps, settled
    when no robot moves 0.2 of a cell for 3 steps, only the largest free component.

    \b
    Examples:
      gridcov run maps/ros/willow_2010/willow-2010-02-18-0.10.yaml --robots 12 --out runs/willow
      gridcov run examples/paper_experiment.toml
      gridcov run examples/paper_experiment.toml --robots 30 --out runs/paper30
      gridcov run maps/u_passage.yaml --robots 50 --start corner --deploy --out runs/u_deploy
      gridcov run maps/office.yaml --starts starts.csv --inflate 0.2 --sensing-radius 2
      gridcov run maps/office.yaml --robots 6 --waypoints --waypoint-spacing 1 --out runs/office
      gridcov run --resume --out runs/willow --snapshots 5,15
    """
    if waypoint_spacing is not None and not waypoints:
        raise click.UsageError("--waypoint-spacing goes with --waypoints")
    if waypoint_spacing is not None and not waypoint_spacing > 0:
        raise click.BadParameter(f"expected a positive number of metres, got {waypoint_spacing}",
                                 param_hint="'--waypoint-spacing'")
    deploy, assign = options.pop("deploy", None), options.pop("assign", None)
    overrides = {OVERRIDES[k]: v for k, v in options.items() if k in OVERRIDES}
    if density_resize:
        if density is None or density.get("kind") != "image":
            raise click.UsageError("--density-resize goes with --density IMAGE")
        density["resize"] = True
    if density is not None:
        overrides["density"] = density
    if starts_file is not None:
        if overrides.get("robots.start") is not None:
            raise click.UsageError("--start (a mode) and --starts (a file of positions): give one of them")
        if overrides.get("robots.count") not in (None, len(starts_file)):
            raise click.UsageError(f"--robots {overrides['robots.count']} but --starts lists {len(starts_file)} "
                                   f"positions; leave out --robots")
        overrides["robots.start"], overrides["robots.count"] = starts_file, len(starts_file)
    if assign is not None and not deploy:
        raise click.UsageError("--assign goes with --deploy")
    if deploy:
        overrides["deploy.objective"] = assign or "total"
    progress = None if quiet else ProgressLine("gridcov run")
    command = ["gridcov", *(ctx.find_root().obj or {}).get("argv", [])]
    if resume and overwrite:
        raise click.UsageError("--resume continues a run and --overwrite replaces it; give one of them")
    scenario = None
    if source is not None:
        scenario = _scenario(source, overrides)
    elif not resume:
        raise click.UsageError("Missing argument 'MAP|SCENARIO' (or --resume --out DIR to continue a run).")
    elif out is None:
        raise click.UsageError("--resume needs --out DIR (the run folder), or the MAP|SCENARIO it ran")
    else:
        computing = sorted(k for k, v in overrides.items() if v is not None and not k.startswith(OUTPUT_SECTION))
        if computing:
            raise click.UsageError("--resume without MAP|SCENARIO continues with the run's own inputs; leave out "
                                   "the options that change them (only the pictures' options may change)")
        if any(v is not None for v in overrides.values()):     # the pictures' options, on the run's scenario
            summary = read_summary(Path(out))
            saved = Scenario.from_dict(summary["scenario"], source=f"{Path(out) / 'summary.json'}")
            scenario = saved.with_overrides(overrides, source="command line")
    if resume:
        def work():
            return resume_run(out if out is not None else output_dir(scenario), scenario=scenario,
                              progress=progress, catch_sigterm=True, command=command)
    else:
        def work():
            return run_scenario(scenario, out, overwrite=overwrite, progress=progress, catch_sigterm=True,
                                command=command, source=_source_name(source))
    result = run_with_progress(ctx, "gridcov run", progress, RunInterrupted, work)
    if waypoints:
        from ..ros.waypoints import write_waypoints

        trajectory = result.coverage
        final_goals = trajectory.goals[-1] if len(trajectory.goals) else trajectory.positions[-1]
        with open_folder(result.out_dir) as folder:       # the run's own files: in its manifest, under its lock
            folder.expect(*(f"waypoints/robot_{i}.yaml" for i in range(len(final_goals))))
            written = write_waypoints(Path(result.out_dir) / "waypoints", final_goals,
                                      positions=trajectory.positions, spacing=waypoint_spacing,
                                      overwrite=overwrite or resume)
        if not quiet:
            click.echo(f"{Path(result.out_dir) / 'waypoints'}: {len(written)} Nav2 FollowWaypoints goal files")
    if not quiet:
        s = result.summary
        cycle = s["cycle"] and (s["cycle"]["returned_to_step"], s["cycle"]["period"])
        words = stop_words(s["stop_reason"], s["steps"], converged_step=s["converged_step"], cycle=cycle,
                           limit=s["iterations"])
        what = "detection" if result.coverage.settings.get("objective") == "detection" else "H"
        sign = -1 if what == "detection" else 1
        click.echo(f"{result.out_dir}: {len(result.coverage.positions[0])} robots, {words}, "
                   f"{what} {sign * s['initial_cost']:.4g} -> {sign * s['final_cost']:.4g}; "
                   f"{len(s['files'])} files in {s['timings']['total_s']:.1f} s")


def _source_name(source: str) -> str:
    return source if source.lower().endswith(".toml") else "command line"


def _scenario(source: str, overrides: dict) -> Scenario:
    path = Path(source)
    if path.suffix.lower() == ".toml":
        scenario = load_scenario(path)
    else:
        if not path.exists():
            raise MapFileError(f"{source}: no such map file")
        scenario = Scenario.from_dict({"map": {"path": source}, "name": map_name(path)}, source="command line")
    return scenario.with_overrides(overrides, source="command line")
