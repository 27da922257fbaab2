--voxel-size: 0.002
roi-min: "-0.3,-0.3,0.0"
roi_max: "0.3,0.3,0.4"
plane-distance: 0.004
outlier-stddev: 2.5
verbose: true
