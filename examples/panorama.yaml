# Equirectangular panoramas (level camera, for VR) along a camera path read from a Terragen script,
# 5 tweens between its keyframes.
#   farm run examples/panorama.yaml    → renders/panorama/panorama.0001.exr … (2048×1024)
name: panorama
output: ../renders/panorama
terrain:
  fbm: {seed: 21, size: 257, cell: 30, height: 1100}
camera:
  tgs: flyover.tgs
  tweens: 5
view:
  equirect: {width: 2048, face_size: 512}
render: {engine: builtin, format: exr, samples: 2}
