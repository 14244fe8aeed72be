# A low flight, 30-40 m above a generated terrain, with render-time sub-cell detail (rock and ground texture
# below the 30 m grid, fading with distance) and a drifting cloud deck that shades the ground.
#   farm run examples/lowflight.yaml     → renders/lowflight/lowflight.0000.png … lowflight.0023.png
name: lowflight
output: ../renders/lowflight
frames: 0-23

terrain:
  fbm: {seed: 7, size: 257, cell: 30, height: 900, octaves: 8}

camera:
  interpolation: spline
  keyframes:
    - {frame: 0,  position: [2400, 2500, 250], heading: 56, pitch: -8, fov: 70}
    - {frame: 12, position: [2850, 2800, 140], heading: 56, pitch: -6, fov: 70}
    - {frame: 23, position: [3300, 3100, 330], heading: 56, pitch: -8, fov: 70}

view:
  mono: {width: 480, height: 270}

render:
  engine: builtin
  format: png
  samples: 2
  sun_heading: 120
  sun_elevation: 25
  detail: {amplitude: 3.0}                 # metres on rock; grass 0.35×, snow 0.15×
  clouds:                                  # a script's CloudPos/CloudVel would move it instead
    coverage: 0.45
    height: 1400
    scale: 2500
    velocity: [15, 90]                     # 15 m per frame toward the east

cluster:
  local: {workers: 2, threads: 1}
