# A dome master flight: each frame is rendered as 5 cube faces and stitched into a 1024² angular fisheye.
#   farm run examples/dome.yaml        → renders/dome/dome.0000.exr …
name: dome
output: ../renders/dome
frames: 0-11
terrain:
  fbm: {seed: 11, size: 257, cell: 30, height: 1300, octaves: 8}
camera:
  keyframes:
    - {frame: 0,  position: [2000, 1500, 1700], heading: 30, pitch: 0}
    - {frame: 11, position: [4500, 4200, 1500], heading: 50, pitch: 0}
view:
  fisheye: {size: 1024, face_size: 512, aperture: 180, tilt: 60, keep_faces: false}
render:
  engine: builtin
  format: exr
  samples: 2
