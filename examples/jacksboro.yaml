# A flight over a real place: the USGS 3″ DEM around Jacksboro, Tennessee (matplotlib's sample DEM, written as a
# lon/lat GeoTIFF by examples/data/make_jacksboro.py), reprojected to the UTM zone of its centre (16N, 84.25°W),
# voids filled (this tile has none), its main stream and a road drawn on it, hypsometric tint and contours every
# 50 m; the keyframes are in longitude, latitude and altitude.
#   farm run examples/jacksboro.yaml     → renders/jacksboro/jacksboro.0000.png … jacksboro.0023.png
name: jacksboro
output: ../renders/jacksboro
frames: 0-23

terrain:
  dem: {path: data/jacksboro.tif, crs: auto, fill_voids: true, exaggeration: 1.0}

camera:
  geo: true                        # positions are [longitude, latitude, altitude in metres]
  keyframes:
    - {frame: 0,  position: [-84.19, 36.43, 2700], heading: 305, pitch: -24, fov: 70}
    - {frame: 12, position: [-84.26, 36.46, 2500], heading: 318, pitch: -24, fov: 70}
    - {frame: 23, position: [-84.32, 36.50, 2300], heading: 335, pitch: -22, fov: 70}

view:
  mono: {width: 640, height: 360}

render:
  engine: builtin
  format: png
  samples: 2
  sun_heading: 135
  sun_elevation: 35
  style:
    hypsometric: {ramp: terrain, low: 0, high: 1500, legend: true}
    contours: {interval: 50, index: 5}
  overlays:
    - path: data/jacksboro_features.geojson
      style: {by: kind, colours: {river: [0.15, 0.4, 0.95], road: [0.9, 0.15, 0.1], peak: [1, 1, 1]}, width: 3, units: px, label: name}

cluster:
  local: {workers: 2, threads: 1}
