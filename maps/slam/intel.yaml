# Written for gridcov: the Intel Research Lab SLAM map ships without a YAML;
# 0.05 m per pixel is the value it is usually used at.
image: intel.pgm
resolution: 0.05
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
