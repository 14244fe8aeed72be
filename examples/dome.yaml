# A dome master flight: each frame is rendered as 5 cube faces and stitched into a 1024² angular fisheye,
# then delivered as a show: an HEVC movie for dome playback, a ProRes 4444 master and a PNG sequence.
#   farm run examples/dome.yaml        → renders/dome/dome.0000.exr …, renders/dome/deliver/dome.mp4 …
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
deliver:                           # docs/delivery.md; each is verified by decoding it
  # HEVC Main10 for the dome's player; a real show keeps the defaults (gop: one second, chunk: 8 GOPs)
  - movie: {name: dome, codec: hevc, fps: 30, gop: 6, chunk: 6}
  - movie: {name: dome_master, codec: prores_4444, fps: 30}     # → deliver/dome_master.mov
  - sequence: {name: dome_show, format: png, bits: 8}          # → deliver/dome_show/dome_show_00000.png …
