# A short flight over a generated terrain: 48 frames at 480x270, rendered on a local dask cluster.
#   farm run examples/flight.yaml        → renders/flight/flight.0000.png … flight.0047.png
name: flight
output: ../renders/flight          # relative to this file: renders/flight/ at the repository root
frames: 0-47

terrain:
  fbm: {seed: 7, size: 257, cell: 30, height: 1400, octaves: 8}

camera:
  interpolation: spline
  keyframes:
    - {frame: 0,  position: [800, 900, 1900],   heading: 40, pitch: -18, fov: 70}
    - {frame: 24, position: [3600, 3300, 1600], heading: 60, pitch: -14, bank: -6, fov: 70}
    - {frame: 47, position: [6300, 4600, 1500], heading: 80, pitch: -12, fov: 70}

view:
  mono: {width: 480, height: 270}

render:
  engine: builtin
  format: png
  samples: 2

cluster:
  local: {workers: 2, threads: 1}
