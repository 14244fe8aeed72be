# Omni-directional stereo panoramas for a headset: both eyes in one image, left on top (2048 x 2048),
# a level camera low over the ground; hyperstereo (a 3 m IPD) so the hills keep their depth.
#   farm run examples/ods_panorama.yaml    → renders/ods_panorama/ods_panorama.0000.png …
name: ods_panorama
output: ../renders/ods_panorama
frames: 0-3
terrain:
  fbm: {seed: 21, size: 257, cell: 30, height: 1100}
camera:
  keyframes:
    - {frame: 0, position: [3000, 2600, 1250], heading: 20, pitch: 0}
    - {frame: 3, position: [3300, 3000, 1250], heading: 35, pitch: 0}
view:
  ods: {width: 2048, layout: top_bottom, ipd: 3, zero_parallax: 600, falloff: 60}
render:
  engine: builtin
  format: png
  samples: 4
