# Continental drift as a terrain morph (Bourke's Beier–Neely field morphing): one terrain per frame,
# the land along the first line slides east while a ridge rotates; each frame's render needs only its own terrain.
#   farm run examples/drift.yaml       → renders/drift/drift.0000.png …
name: drift
output: ../renders/drift
frames: 0-23
terrain:
  morph:
    from: 3          # fBm seeds (or .ter / .exr files)
    to: 4
    size: 129
    cell: 60
    height: 1500
    lines:           # [start line, stop line], each [[x0, y0], [x1, y1]] in grid points
      - [[[20, 30], [60, 30]], [[50, 30], [90, 30]]]
      - [[[64, 80], [64, 120]], [[70, 84], [100, 112]]]
camera:
  keyframes:
    - {frame: 0, position: [3840, -2500, 6500], heading: 0, pitch: -50, fov: 60}
view:
  mono: {width: 480, height: 360}
render: {engine: builtin, format: png}
