"""``gridcov ros``: the coverage node beside Nav2; ``gridcov ros agent``: one robot of the
distributed controller in its own process. Both need the ``ros`` extra."""

from __future__ import annotations

import math

import click
from click.core import ParameterSource

from ..choices import CENTROID_LAWS, COVERAGE_OBJECTIVES, FALLOFFS, METHODS, method_for


def _sensing(radius, falloff, scale):
    if radius is None:
        if falloff is not None or scale is not None:
            raise click.UsageError("--falloff and --sensing-scale go with --sensing-radius")
        return None
    from ..sensing import Sensing

    return Sensing(radius, falloff or "exponential", scale)


def _law_extra(radius, objective, sensing_radius, method) -> dict:
    """The range-limited cells and the objective, as Coverage takes them, checked here
    (before ROS loads)."""
    extra = {}
    if radius is not None:
        if not (radius > 0 and math.isfinite(radius)):
            raise click.BadParameter(f"expected a number > 0 in metres, got {radius!r}", param_hint="'--radius'")
        extra["radius"] = radius
    if objective == "detection":
        if sensing_radius is None or method != "dijkstra" or radius is not None:
            raise click.UsageError("--objective detection needs --sensing-radius, --method dijkstra (or no --method) "
                                   "and no --radius")
        extra["objective"] = objective
    return extra


def law_options(func):
    """The controller options shared with ``gridcov run`` (method, centroid law) and the
    sensing model of a scenario's [sensing] section."""
    options = [
        click.option("--method", type=click.Choice(METHODS), default=None,
                     help="Geodesic distances: exact any-angle (default: the true geodesic), exact grid Dijkstra "
                          "(the default with --objective detection, which runs on it only), or fast marching."),
        click.option("--centroid", type=click.Choice(CENTROID_LAWS), default="projected", show_default=True,
                     help="Goal law."),
        click.option("--sensing-radius", type=float, default=None, metavar="M",
                     help="Also report the paper's detection value with this sensing radius."),
        click.option("--falloff", type=click.Choice(FALLOFFS), default=None,
                     help="Detection falloff with --sensing-radius (default exponential)."),
        click.option("--sensing-scale", type=float, default=None, metavar="M",
                     help="Exponential falloff scale (default radius / 2)."),
        click.option("--radius", type=float, default=None, metavar="M",
                     help="Range-limited cells: each robot covers what lies within M metres of it."),
        click.option("--objective", type=click.Choice(COVERAGE_OBJECTIVES), default="locational", show_default=True,
                     help="Lloyd's locational cost, or the detection value of --sensing-radius (ascended once "
                          "the team has settled)."),
    ]
    for option in reversed(options):
        func = option(func)
    return func


@click.group(invoke_without_command=True)
@click.option("--robots", metavar="NS,NS,...", help="Robot namespaces, e.g. robot_0,robot_1,robot_2.")
@click.option("--map", "map_path", type=click.Path(), default=None, metavar="FILE",
              help="A map file (as gridcov run takes) instead of the map topic.")
@click.option("--map-topic", default="/map", show_default=True,
              help="nav_msgs/OccupancyGrid topic (map_server's QoS: reliable, transient local).")
@click.option("--pose-topic", default="amcl_pose", show_default=True,
              help="Each robot's pose topic, under its namespace unless it starts with '/'.")
@click.option("--pose-type", type=click.Choice(["PoseWithCovarianceStamped", "PoseStamped", "Odometry"]),
              default="PoseWithCovarianceStamped", show_default=True, help="Message type of the pose topic.")
@click.option("--goal-topic", default="goal_pose", show_default=True,
              help="Each robot's goal topic (geometry_msgs/PoseStamped), under its namespace.")
@click.option("--frame", "frame_id", default="map", show_default=True, help="The frame of poses and goals.")
@click.option("--rate", type=float, default=2.0, show_default=True, help="Goal updates per second.")
@click.option("--min-move", type=float, default=0.1, show_default=True, metavar="M",
              help="Publish a robot's goal when it moved more than this from the one last sent.")
@click.option("--timeout", type=float, default=10.0, show_default=True, metavar="S",
              help="Drop a robot whose pose is older than this (0: never); it comes back when heard.")
@click.option("--tol", type=float, default=0.01, show_default=True, metavar="M",
              help="Once a robot has arrived (within --min-move of its goal), send it a goal that moved more "
                   "than this; settled when none did for 3 ticks.")
@click.option("--density", default=None, metavar="uniform|IMAGE",
              help="Uniform, or an image over the map's extent (brighter is denser).")
@click.option("--density-topic", default=None, metavar="TOPIC",
              help="An OccupancyGrid of density values 0..100 (re-read when it changes).")
@law_options
@click.option("--unknown", type=click.Choice(["obstacle", "free"]), default="obstacle", show_default=True,
              help="What unknown map cells become.")
@click.option("--largest-component", is_flag=True, help="Keep only the map's largest free component.")
@click.option("--node-name", default="gridcov", show_default=True, help="The ROS node's name.")
@click.option("--use-sim-time", is_flag=True, help="Use /clock (simulation) for rates and timeouts.")
@click.pass_context
def ros(ctx, robots, map_path, map_topic, pose_topic, pose_type, goal_topic, frame_id, rate, min_move, timeout,
        tol, density, density_topic, method, centroid, sensing_radius, falloff, sensing_scale, radius, objective,
        unknown, largest_component, node_name, use_sim_time):
    """Run the coverage controller as a ROS 2 node: poses in, Nav2 goals out.

    Subscribes to the map (/map) and each robot's /NS/amcl_pose; publishes each robot's
    goal on /NS/goal_pose whenever it moves by more than --min-move, and
    /gridcov/markers, /gridcov/partition and /gridcov/status for RViz and logs. Stop it
    with Ctrl-C.

    \b
    Examples:
      gridcov ros --robots robot_0,robot_1,robot_2
      gridcov ros --robots tb3_0,tb3_1 --map maps/office.yaml --pose-topic odom --pose-type Odometry
      gridcov ros agent --name robot_1 --team robot_0,robot_1,robot_2
    """
    if ctx.invoked_subcommand is not None:
        given = [name for name in ctx.params if ctx.get_parameter_source(name) != ParameterSource.DEFAULT]
        if given:
            listed = ", ".join("--" + name.replace("_", "-") for name in given)
            raise click.UsageError(f"{listed}: options of the coverage node, not of "
                                   f"gridcov ros {ctx.invoked_subcommand}")
        return
    if robots is None:
        raise click.UsageError("Missing option '--robots' (robot namespaces, e.g. robot_0,robot_1)")
    method = method_for(method, objective)
    extra = _law_extra(radius, objective, sensing_radius, method)
    from ..ros import require_ros

    require_ros("gridcov ros")
    from ..ros.node import spin_node
    from ..ros.settings import NodeSettings, check_ros_name

    settings = NodeSettings(
        robots=robots, map_path=map_path, map_topic=map_topic, pose_topic=pose_topic, pose_type=pose_type,
        goal_topic=goal_topic, frame_id=frame_id, rate=rate, min_move=min_move, timeout=timeout, tol=tol,
        density=density, density_topic=density_topic, method=method, centroid=centroid,
        sensing=_sensing(sensing_radius, falloff, sensing_scale), unknown=unknown,
        largest_component=largest_component, extra=extra)
    args = ["gridcov", "--ros-args", "-p", "use_sim_time:=true"] if use_sim_time else None
    check_ros_name(node_name, "--node-name")
    ctx.exit(spin_node(settings, args=args, node_name=node_name,
                       log=lambda text: click.echo(f"gridcov ros: {text}", err=True)))


def _point(ctx, param, value):
    if value is None:
        return None
    try:
        x, y = (float(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(f"expected X,Y in metres, e.g. 1.5,2.0; got {value!r}", ctx=ctx, param=param) from None
    return (x, y)


@ros.command()
@click.option("--name", required=True, help="This robot's name (its namespace), one of --team.")
@click.option("--team", required=True, metavar="NAME,NAME,...",
              help="Every robot of the team in one order, the same for all (ids are positions in it).")
@click.option("--map", "map_path", type=click.Path(), default=None, metavar="FILE",
              help="A map file instead of the map topic.")
@click.option("--map-topic", default="/map", show_default=True, help="nav_msgs/OccupancyGrid topic.")
@click.option("--lockstep", is_flag=True,
              help="Step with the team, phase by phase, moving itself (simulation; equals gridcov.distributed.run).")
@click.option("--start", callback=_point, metavar="X,Y", help="Start position (lock-step; live robots use their pose).")
@click.option("--steps", type=int, default=0, show_default=True,
              help="Steps to run (0: until settled in lock-step, until stopped live).")
@click.option("--rate", type=float, default=1.0, show_default=True, help="Live: steps per second (wall clock).")
@click.option("--comm-range", type=float, default=math.inf, metavar="M",
              help="Hear only teammates within this many metres (default: all).")
@click.option("--centroid", type=click.Choice(CENTROID_LAWS), default="projected", show_default=True,
              help="Goal law.")
@click.option("--max-speed", type=float, default=None, metavar="M/S",
              help="Lock-step: metres per second along the free path (default: jump to the goal).")
@click.option("--dt", type=float, default=1.0, show_default=True, help="Seconds per step (for --max-speed).")
@click.option("--neighbour-timeout", type=int, default=3, show_default=True,
              help="Forget a neighbour whose news is older than this many steps.")
@click.option("--timeout", type=float, default=10.0, show_default=True, metavar="S",
              help="Lock-step: step without a teammate silent this long, until it is heard again.")
@click.option("--wait", type=float, default=60.0, show_default=True, metavar="S",
              help="How long to wait for the team's hello, the map and the first pose.")
@click.option("--density", default=None, metavar="uniform|IMAGE", help="Density every robot knows.")
@click.option("--radio-topic", default="/gridcov/radio", show_default=True,
              help="The team's topic (std_msgs/UInt8MultiArray).")
@click.option("--pose-topic", default="amcl_pose", show_default=True, help="Live: this robot's pose topic.")
@click.option("--pose-type", type=click.Choice(["PoseWithCovarianceStamped", "PoseStamped", "Odometry"]),
              default="PoseWithCovarianceStamped", show_default=True, help="Live: the pose topic's type.")
@click.option("--goal-topic", default="goal_pose", show_default=True, help="Live: where goals go, for Nav2.")
@click.option("--frame", "frame_id", default="map", show_default=True, help="Frame of poses and goals.")
@click.option("--min-move", type=float, default=0.1, show_default=True, metavar="M",
              help="Live: publish a goal when it moved more than this.")
@click.option("--listeners", type=int, default=0, show_default=True,
              help="Lock-step: before step 0 also wait for this many other radio subscribers (a recorder).")
@click.pass_context
def agent(ctx, **options):
    """Run one robot of the distributed controller (gridcov.distributed.RobotAgent) in
    this process, talking to its team over ROS 2: the same position, cell and handover
    bytes as the simulated radio, filtered by --comm-range.

    \b
    Examples (one process per robot):
      gridcov ros agent --name robot_1 --team robot_0,robot_1,robot_2
      gridcov ros agent --name r0 --team r0,r1 --map maps/office.yaml --lockstep --start 1,1 --steps 50
    """
    from ..ros import require_ros

    require_ros("gridcov ros agent")
    from ..ros.agent import run_agent
    from ..ros.settings import AgentOptions

    opts = AgentOptions(**options)
    run_agent(opts, log=lambda text: click.echo(f"gridcov ros agent: {text}", err=True))
    ctx.exit(0)
