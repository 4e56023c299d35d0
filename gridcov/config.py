"""Tunables, in one place.

Change them for a session with plain assignment, e.g. ``gridcov.config.MAX_CELLS = 2**28``.
"""

#: Largest map, in cells, that loaders and kernels accept. Guards against decompression
#: bombs and against allocations that cannot fit; 8192 x 8192 by default. Loaders also
#: take ``max_cells=`` per call.
MAX_CELLS = 8192 * 8192

#: Bytes a partition may allocate (see gridcov/_memory.py for what it needs per cell);
#: a larger one raises MemoryLimitError before allocating. None: 75 % of the machine's
#: memory (or of the control group's limit); 0 turns the check off.
MEMORY_BUDGET = None

#: Resolution (metres per cell) given to maps whose file carries none (images, MovingAI
#: ``.map``, ``.npy``).
DEFAULT_RESOLUTION = 0.05

#: ROS map_server defaults for image thresholds.
DEFAULT_FREE_THRESH = 0.196
DEFAULT_OCCUPIED_THRESH = 0.65

#: Fast marching seeds every cell whose centre lies within this many cells of a site
#: with its exact Euclidean distance (a point source seeded as one cell costs several
#: per cent of accuracy near the source).
FMM_SEED_RADIUS = 2.0

#: Fast marching calls a cell seen from its site when its travel time is within this
#: fraction of the straight-line distance (the marcher's own error is up to 2.5 %).
FMM_VISIBLE_SLACK = 0.03

#: Width, in cells of travel time, of one bucket of the fast-marching queue. Half a
#: cell keeps the error of the ordering far below that of the scheme (the maximum
#: error on an empty map is unchanged from 1/16 down); a whole cell does not.
FMM_BUCKET_WIDTH = 0.5

#: Fast marching on maps with at least this many free cells runs as two halves and their
#: join (see gridcov._kernels.fmm_split.march_split): on two cores when there are two, one
#: after the other otherwise, so the result depends on the map and never on the cores.
#: Its travel times differ from one march over the whole map only as much as the
#: untidy queue's order makes them differ anyway (well inside the marcher's accuracy).
FMM_SPLIT_MIN_CELLS = 1 << 18

#: Rows per chunk in the parallel reductions (centroids, moments, cost). Fixed so that
#: the summation order, and therefore every result, is the same on any number of cores.
REDUCTION_CHUNK_ROWS = 256

#: Output files are flushed to the disk (fsync of the file, then of its folder after the
#: rename) before a write counts as done, so a crash of the machine loses at most the
#: file being written. False trades that for speed on a disk that is slow to sync.
FSYNC = True

#: Threads for the row-chunked kernels (initialisation, moments, distance conversion);
#: 0 means one per available core. Results do not depend on it.
THREADS = 0

#: Row-chunked passes (moments, conversions, set-up) over fewer cells than this run on
#: the calling thread alone: handing work to another thread costs more than it saves.
#: Results do not depend on it.
PARALLEL_MIN_CELLS = 1 << 17

#: Dijkstra partitions of maps with at least this many free cells run on two cores (two
#: halves at once, joined exactly) when two are available; smaller ones on one.
SPLIT_MIN_CELLS = 1 << 18

#: An incremental partition update is replaced by a fresh one when the cells it would
#: redo (moved robots' cells, plus twice the cells expected to be regrown by the queue)
#: exceed this many times the free cells (``last_update["work"]``). Measured with 64
#: robots, one core for the queues: an update costs as much as a fresh partition at
#: 0.8-1.2 on office 256^2 (whose fresh partition is cheapest per cell), 1.0-1.2 on
#: Willow, 1.2 on Intel, and 1.2-1.7x it at 1.25-1.35. Results do not depend on it.
INCREMENTAL_MAX_WORK = 1.2

#: After an incremental update the published arrays and the moments are redone on the
#: boxes that changed (one core) unless that work, counted as the stale cells plus
#: MOMENTS_BOX_COST per cell of the changed labels' boxes, exceeds PUBLISH_WHOLE_CELLS
#: times the map's cells: then one pass over the map (all cores) converts and sums.
#: Measured on one core on Intel (27 % free), 64 robots: 0.43 ns per stale cell, 2 ns
#: per box cell, 1.1 ns per map cell (4.1 on the dense office 2048 x 2048, whose stale
#: cells cost 2.1); the whole pass runs on two cores. Results do not depend on them.
MOMENTS_BOX_COST = 4.5
PUBLISH_WHOLE_CELLS = 2.0
