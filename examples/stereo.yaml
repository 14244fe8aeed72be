# A stereo pair per frame, rendered directly as off-axis frustums by the built-in renderer.
#   farm run examples/stereo.yaml      → renders/stereo/stereo.0000.L.png, stereo.0000.R.png, …
name: stereo
output: ../renders/stereo
frames: 0-23
terrain:
  ridged: {seed: 5, size: 257, cell: 30, height: 1200}
camera:
  keyframes:
    - {frame: 0,  position: [1200, 800, 1500], heading: 30, pitch: -15, fov: 60}
    - {frame: 23, position: [3000, 3400, 1350], heading: 45, pitch: -12, fov: 60}
view:
  stereo: {width: 640, height: 360, eye_separation: 20, zero_parallax: 2500, method: offaxis}
render: {engine: builtin, format: png, samples: 2}
