"""``gridcov partition MAP --sites FILE``: the geodesic Voronoi partition of given sites."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import click
import numpy as np

from .. import density as densities
from .._atomic import atomic_path, refuse_existing
from ..choices import DEFAULT_METHOD, METHODS
from ..errors import InputError, describe
from ..partition import geodesic_voronoi
from .options import checked, map_argument, map_options, open_map, overwrite_option


def read_sites(path) -> np.ndarray:
    """(N, 2) sites in metres from a CSV with columns x and y (others ignored) or JSON:
    a list of [x, y] or {"x": .., "y": ..}, or {"sites": that list}."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such sites file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: expected a CSV or JSON text file of sites") from None
    if path.suffix.lower() == ".json":
        return _sites_from_json(path, text)
    return _sites_from_csv(path, text)


def _number(value, where: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not math.isfinite(number):
        raise InputError(f"{where}: expected a finite number of metres, got {describe(value)}")
    return number


def _sites_from_csv(path: Path, text: str) -> np.ndarray:
    rows = list(csv.reader(io.StringIO(text)))
    rows = [r for r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise InputError(f"{path}: no sites (expected a header x,y and one site per line)")
    header = [h.strip().lower() for h in rows[0]]
    if "x" not in header or "y" not in header:
        raise InputError(f"{path}: line 1: expected a header with columns x and y, got {','.join(rows[0])!r}")
    ix, iy = header.index("x"), header.index("y")
    sites = []
    for line, row in enumerate(rows[1:], start=2):
        if len(row) <= max(ix, iy):
            raise InputError(f"{path}: line {line}: expected values in columns x and y, got {','.join(row)!r}")
        sites.append((_number(row[ix].strip(), f"{path}: line {line}: x"),
                      _number(row[iy].strip(), f"{path}: line {line}: y")))
    if not sites:
        raise InputError(f"{path}: no sites below the header")
    return np.array(sites)


def _sites_from_json(path: Path, text: str) -> np.ndarray:
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None
    if isinstance(data, dict):
        if "sites" not in data:
            raise InputError(f"{path}: expected a list of sites or an object with key \"sites\"")
        data = data["sites"]
    if not isinstance(data, list) or not data:
        raise InputError(f"{path}: expected a non-empty list of sites [x, y] or {{\"x\": .., \"y\": ..}}")
    sites = []
    for k, item in enumerate(data):
        where = f"{path}: sites[{k}]"
        if isinstance(item, dict) and "x" in item and "y" in item:
            sites.append((_number(item["x"], f"{where}.x"), _number(item["y"], f"{where}.y")))
        elif isinstance(item, list) and len(item) == 2:
            sites.append((_number(item[0], f"{where}[0]"), _number(item[1], f"{where}[1]")))
        else:
            raise InputError(f"{where}: expected [x, y] or {{\"x\": .., \"y\": ..}}, got {describe(item)}")
    return np.array(sites)


def _density(ctx, param, value):
    if value is None or value == "uniform":
        return None
    if not Path(value).is_file():
        raise click.BadParameter(f"expected \"uniform\" or an image file, got {value!r} (no such file)",
                                 ctx=ctx, param=param)
    return Path(value)


@click.command()
@map_argument
@click.option("--sites", "sites_path", required=True, type=click.Path(dir_okay=False),
              help="CSV with columns x,y or JSON list of [x, y], in metres.")
@click.option("--method", type=click.Choice(METHODS), default=DEFAULT_METHOD, show_default=True,
              help="Exact any-angle distances (the true geodesic, to rounding), exact grid Dijkstra, or fast marching.")
@click.option("--density", callback=_density, metavar="uniform|IMAGE",
              help="Density for masses and centroids: uniform (default) or an image over the map's extent "
                   "with the map's aspect ratio.")
@click.option("--density-resize", is_flag=True, help="Stretch a --density image of another aspect ratio onto the map.")
@click.option("--snap", is_flag=True, help="Move sites on obstacles or off the map to the nearest free cell.")
@click.option("--radius", type=float, callback=checked("robots", "radius"), metavar="M",
              help="Range-limited cells: only what lies within M metres of a site (default: no limit).")
@click.option("--out", "-o", "out", type=click.Path(file_okay=False), default=None,
              help="Folder for partition.png and partition.npz (default: runs/NAME_partition, beside "
                   "gridcov run's runs/NAME).")
@click.option("--dpi", type=click.IntRange(min=20), default=150, show_default=True, help="Image resolution.")
@click.option("--numbers/--no-numbers", default=None, help="Site numbers on the picture (default: up to 40 sites).")
@overwrite_option
@map_options
def partition(map_path, sites_path, method, density, density_resize, snap, radius, out, dpi, numbers, overwrite,
              **map_kwargs):
    """Partition MAP among the sites in FILE along free paths and write partition.png (cells
    in colours, sites as dots with their numbers, centroids as plus signs, a legend) and
    partition.npz (labels, distance, sites, area, mass, centroids, cell_cost, neighbors).

    \b
    Example:
      gridcov partition maps/office.yaml --sites sites.csv      # into runs/office_partition
    where sites.csv holds
      x,y
      2.5,3.0
      14.0,8.5
    """
    from ..frames import FrameRenderer
    from ..render import save_png
    from ..runner.folder import map_name

    out = Path("runs") / f"{map_name(map_path)}_partition" if out is None else Path(out)
    targets = out / "partition.png", out / "partition.npz"
    for target in targets:
        refuse_existing(target, overwrite)
    grid = open_map(map_path, map_kwargs)
    sites = read_sites(sites_path)
    phi = None if density is None else densities.from_image(grid, density,
                                                              resize=True if density_resize else "aspect")
    part = geodesic_voronoi(grid, sites, method=method, density=phi, snap=snap, radius=radius)
    renderer = FrameRenderer(grid, part.n_sites, density=phi, numbers=numbers, long_side_px=round(6 * dpi), dpi=dpi,
                             marks=("robot", "goal"))
    picture = renderer.draw(part.labels, neighbors=part.neighbors, positions=part.sites, goals=part.centroids,
                            title=f"{map_name(map_path)}: {part.n_sites} sites, {method}, "
                                  f"H{'_r' if radius else ''} = {part.cost:.4g}")
    buf = io.BytesIO()
    np.savez_compressed(buf, labels=part.labels, distance=part.distance, sites=part.sites,
                        site_cells=part.site_cells, area=part.area, mass=part.mass,
                        centroids=part.centroids, cell_cost=part.cell_cost, neighbors=part.neighbors,
                        resolution=np.float64(grid.resolution), origin=np.array(grid.origin))
    save_png(picture, targets[0], overwrite=overwrite)
    with atomic_path(targets[1], overwrite=overwrite) as tmp:
        tmp.write_bytes(buf.getvalue())
    limited = "" if radius is None else f", beyond {radius:g} m of every site {part.uncovered_area:.4g} m^2"
    click.echo(f"{targets[0]}, {targets[1]}: {part.n_sites} cells, H{'_r' if radius else ''} = {part.cost:.6g}, "
               f"unreachable {100 * part.unreachable_fraction:.1f} % of free cells{limited}")
