/* tgs-farm report viewer: a dome master on a virtual dome, a panorama to look around in, a stereo pair.
 *
 * Self-contained (inlined into the report; no network). Canvas 2D with a software remap: for the current
 * view a table maps every canvas pixel to a frame pixel (rebuilt only when the view changes), so each frame
 * costs one gather. Frames are data: URLs, which never taint a canvas, so getImageData works from file://.
 *
 * Geometry (docs/conventions.md): view rays in the rig's frame (x right, y up, z forward); yaw turns right,
 * pitch up. Dome master: the dome's axis leans from the zenith toward the front by the tilt; a direction's
 * angle from that axis, over half the aperture, is the radius in the image; the front is at the bottom,
 * right at the right. Equirect: longitude across (the front in the middle), latitude down.
 * The audience seat sits `seat` dome radii behind the centre; a ray from it meets the dome (radius 1).
 */
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("tgs-viewer-data").textContent);
  var root = document.getElementById("tgs-viewer");
  var canvas = root.querySelector("canvas.view");
  var ctx = canvas.getContext("2d", { willReadFrequently: true });
  var W = canvas.width, H = canvas.height;
  var frames = data.frames;
  var DEG = Math.PI / 180;
  var state = {
    frame: 0, playing: false, yaw: data.yaw || 0, pitch: data.pitch === undefined ? 20 : data.pitch,
    fov: data.fov || 100, tilt: data.tilt || 0, aperture: data.aperture || 180, seat: 0,
    stereo: data.stereo || "anaglyph"
  };
  var cache = {};     // "index:side" -> {w, h, px: Uint8ClampedArray}
  var lut = null, lutKey = "";
  var drawn = 0;
  var out = ctx.createImageData(W, H);

  function decode(src) {
    return new Promise(function (resolve, reject) {
      var img = new Image();
      img.onload = function () {
        var c = document.createElement("canvas");
        c.width = img.naturalWidth; c.height = img.naturalHeight;
        var g = c.getContext("2d", { willReadFrequently: true });
        g.drawImage(img, 0, 0);
        resolve({ w: c.width, h: c.height, px: g.getImageData(0, 0, c.width, c.height).data, img: img });
      };
      img.onerror = function () { reject(new Error("cannot decode frame")); };
      img.src = src;
    });
  }

  function texture(i, side) {
    var key = i + ":" + side;
    if (!cache[key]) cache[key] = decode(side === "R" ? frames[i].right : frames[i].src);
    return cache[key];
  }

  // The unit view ray through canvas pixel (px, py) for yaw, pitch and the horizontal fov.
  function basis() {
    var y = state.yaw * DEG, p = state.pitch * DEG;
    var f = [Math.sin(y) * Math.cos(p), Math.sin(p), Math.cos(y) * Math.cos(p)];
    var r = [Math.cos(y), 0, -Math.sin(y)];
    var u = [f[1] * r[2] - f[2] * r[1], f[2] * r[0] - f[0] * r[2], f[0] * r[1] - f[1] * r[0]];  // forward x right
    return { f: f, r: r, u: u, s: Math.tan(state.fov * DEG / 2) };
  }

  function domeIndex(d, tw, th) {
    // from the seat (0, 0, -seat) along d to the dome sphere of radius 1
    var ez = -state.seat, b = ez * d[2], c = ez * ez - 1;
    var s = -b + Math.sqrt(b * b - c);
    var x = d[0] * s, y = d[1] * s, z = ez + d[2] * s;
    var n = Math.sqrt(x * x + y * y + z * z);
    x /= n; y /= n; z /= n;
    var t = state.tilt * DEG, ct = Math.cos(t), st = Math.sin(t);
    var dy = y * ct + z * st, dz = -y * st + z * ct;  // undo the dome's tilt
    var theta = Math.acos(Math.max(-1, Math.min(1, dy)));
    var half = state.aperture * DEG / 2;
    if (theta > half) return -1;
    var phi = Math.atan2(-dz, x), rad = theta / half;
    var u = (rad * Math.cos(phi) + 1) / 2, v = (1 - rad * Math.sin(phi)) / 2;
    var col = Math.min(tw - 1, Math.floor(u * tw)), row = Math.min(th - 1, Math.floor(v * th));
    return (row * tw + col) * 4;
  }

  function panoIndex(d, tw, th) {
    var lam = Math.atan2(d[0], d[2]), phi = Math.asin(Math.max(-1, Math.min(1, d[1])));
    var col = Math.min(tw - 1, Math.floor((lam / (2 * Math.PI) + 0.5) * tw));
    var row = Math.min(th - 1, Math.floor((0.5 - phi / Math.PI) * th));
    return (row * tw + col) * 4;
  }

  function table(tw, th) {
    var key = [data.layout, tw, th, state.yaw, state.pitch, state.fov, state.tilt, state.aperture, state.seat].join(",");
    if (key === lutKey) return lut;
    var B = basis(), map = new Int32Array(W * H), d = [0, 0, 0];
    var index = data.layout === "fisheye" ? domeIndex : panoIndex;
    for (var py = 0; py < H; py++) {
      var sy = (1 - 2 * (py + 0.5) / H) * B.s * H / W;
      for (var px = 0; px < W; px++) {
        var sx = (2 * (px + 0.5) / W - 1) * B.s;
        d[0] = B.f[0] + sx * B.r[0] + sy * B.u[0];
        d[1] = B.f[1] + sx * B.r[1] + sy * B.u[1];
        d[2] = B.f[2] + sx * B.r[2] + sy * B.u[2];
        var n = Math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        d[0] /= n; d[1] /= n; d[2] /= n;
        map[py * W + px] = index(d, tw, th);
      }
    }
    lut = map; lutKey = key;
    return map;
  }

  function fit(img) {
    var k = Math.min(W / img.w, H / img.h), w = img.w * k, h = img.h * k;
    return [(W - w) / 2, (H - h) / 2, w, h];
  }

  function paint(i) {
    var stereo = !!frames[i].right;
    var want = stereo ? [texture(i, "L"), texture(i, "R")] : [texture(i, "L")];
    return Promise.all(want).then(function (tex) {
      if (i !== state.frame) return;  // the user moved on meanwhile
      var o = out.data, a = tex[0];
      if (stereo && state.stereo === "side_by_side") {
        ctx.fillStyle = "#111"; ctx.fillRect(0, 0, W, H);
        var k = Math.min(W / 2 / a.w, H / a.h), w = a.w * k, h = a.h * k;
        ctx.drawImage(a.img, W / 2 - w, (H - h) / 2, w, h);
        ctx.drawImage(tex[1].img, W / 2, (H - h) / 2, w, h);
      } else if (stereo) {  // red from the left eye, green and blue from the right
        var c = document.createElement("canvas"); c.width = W; c.height = H;
        var g = c.getContext("2d", { willReadFrequently: true }), box = fit(a);
        g.drawImage(a.img, box[0], box[1], box[2], box[3]);
        var L = g.getImageData(0, 0, W, H).data;
        g.clearRect(0, 0, W, H); g.drawImage(tex[1].img, box[0], box[1], box[2], box[3]);
        var R = g.getImageData(0, 0, W, H).data;
        for (var q = 0; q < o.length; q += 4) { o[q] = L[q]; o[q + 1] = R[q + 1]; o[q + 2] = R[q + 2]; o[q + 3] = 255; }
        ctx.putImageData(out, 0, 0);
      } else if (data.layout === "fisheye" || data.layout === "equirect") {
        var map = table(a.w, a.h), px = a.px;
        for (var p = 0, q2 = 0; p < map.length; p++, q2 += 4) {
          var s = map[p];
          if (s < 0) { o[q2] = o[q2 + 1] = o[q2 + 2] = 24; }
          else { o[q2] = px[s]; o[q2 + 1] = px[s + 1]; o[q2 + 2] = px[s + 2]; }
          o[q2 + 3] = 255;
        }
        ctx.putImageData(out, 0, 0);
      } else {
        ctx.fillStyle = "#111"; ctx.fillRect(0, 0, W, H);
        var bx = fit(a); ctx.drawImage(a.img, bx[0], bx[1], bx[2], bx[3]);
      }
      drawn++;
      root.dataset.frame = String(i);
      root.dataset.drawn = String(drawn);
      label.textContent = "frame " + frames[i].frame + " (" + (i + 1) + "/" + frames.length + ")";
      scrub.value = String(i);
    });
  }

  // -- controls ----------------------------------------------------------------------------------------
  var q = function (sel) { return root.querySelector(sel); };
  var play = q("button.play"), scrub = q("input.scrub"), label = q("span.label");
  scrub.max = String(frames.length - 1);
  function bind(sel, key) {
    var el = q(sel);
    if (!el) return;
    el.value = String(state[key]);
    el.addEventListener("input", function () { state[key] = el.type === "range" ? Number(el.value) : el.value; paint(state.frame); });
  }
  bind("input.tilt", "tilt"); bind("input.seat", "seat"); bind("input.fov", "fov"); bind("select.stereo", "stereo");
  scrub.addEventListener("input", function () { state.frame = Number(scrub.value); paint(state.frame); });
  var timer = null;
  function setPlaying(on) {
    state.playing = on;
    play.textContent = on ? "pause" : "play";
    if (timer) { clearInterval(timer); timer = null; }
    if (on) {
      var busy = false;
      timer = setInterval(function () {
        if (busy) return;
        busy = true;
        state.frame = (state.frame + 1) % frames.length;
        paint(state.frame).then(function () { busy = false; }, function () { busy = false; });
      }, 1000 / (data.fps || 12));
    }
  }
  play.addEventListener("click", function () { setPlaying(!state.playing); });
  var drag = null;
  canvas.addEventListener("pointerdown", function (e) { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", function () { drag = null; });
  canvas.addEventListener("pointermove", function (e) {
    if (!drag) return;
    var k = state.fov / W;
    state.yaw = (state.yaw - (e.clientX - drag[0]) * k + 540) % 360 - 180;
    state.pitch = Math.max(-89, Math.min(89, state.pitch + (e.clientY - drag[1]) * k));
    drag = [e.clientX, e.clientY];
    if (!state.playing) paint(state.frame);
  });

  // For scripts and tests: set the view or the frame, then wait for the picture.
  window.tgsViewer = {
    state: state,
    set: function (values) {
      for (var k in values) state[k] = values[k];
      [["input.tilt", "tilt"], ["input.seat", "seat"], ["input.fov", "fov"], ["select.stereo", "stereo"]].forEach(function (b) {
        var el = q(b[0]);
        if (el) el.value = String(state[b[1]]);  // the controls show what a script set
      });
      return paint(state.frame);
    },
    play: function () { setPlaying(true); },
    pause: function () { setPlaying(false); },
    drawn: function () { return drawn; },
    ready: paint(0)
  };
})();
