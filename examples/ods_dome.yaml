# A stereo dome master flight (omni-directional stereo): each frame is a pair of 1024² angular fisheyes,
# one per eye, each pixel's ray starting from its own eye on the IPD circle (the builtin renderer, no faces).
#   farm run examples/ods_dome.yaml    → renders/ods_dome/ods_dome.0000.L.png, ods_dome.0000.R.png, …
name: ods_dome
output: ../renders/ods_dome
frames: 0-11
terrain:
  fbm: {seed: 11, size: 257, cell: 30, height: 1300, octaves: 8}
camera:
  keyframes:
    - {frame: 0,  position: [2000, 1500, 1700], heading: 30, pitch: 0}
    - {frame: 11, position: [4500, 4200, 1500], heading: 50, pitch: 0}
view:
  ods_fisheye: {size: 1024, aperture: 180, tilt: 60, ipd: 12, zero_parallax: 1500, falloff: 60}
render:
  engine: builtin
  format: png
  samples: 4
