#!/usr/bin/env python3
"""A stand-in for Terragen Classic's command line, run for real as a subprocess by the tests.

    fake_terragen.py -hide -exit -w world.tgw -t terrain.ter -s script.tgs <frame|all>

Like Terragen it runs the whole script, renders only the FRends of the asked
frame, and writes each image as a BMP named after InitAnim (base + 4-digit
frame). The "world file" here is text, ``key = value`` lines:

    size = 64 32        image width and height
    mode = ok           ok | fail | hang | nothing | garbage
    spawn = 1           (hang) start a child that also hangs, to test killing the tree
    pidfile = PATH      (hang) where to write the pids

Each rendered frame also gets ``<image>.json`` with the camera the script set,
so tests can check what the adapter wrote.
"""
from __future__ import annotations

import json
import re
import os
import subprocess
import sys
import time


def parse_args(argv):
    opts = {"frames": None}
    it = iter(argv)
    for a in it:
        if a in ("-hide", "-exit"):
            continue
        if a in ("-w", "-t", "-s"):
            opts[a] = next(it)
        else:
            opts["frames"] = a
    return opts


def run_script(path):
    """(base, frame, camera) for every FRend, executing InitAnim/CamPos/CamH/CamP/CamB/Zoom/SunDir."""
    with open(path, "rb") as f:
        raw = f.read()
    if b"\r\n" not in raw:
        sys.exit("script has no CRLF line ends")  # real Terragen for Windows needs them
    state = {"pos": [0.0, 0.0, 0.0], "h": 0.0, "p": 0.0, "b": 0.0, "zoom": 1.0, "sun": None}
    base, frame, out = "", 1, []
    for line in raw.decode().splitlines():
        line = line.strip()
        if not line or line.startswith(";"):
            continue
        words = line.replace(",", " ").split()
        cmd, args = words[0].lower(), words[1:]
        if cmd == "initanim":
            m = re.match(r'(?i)initanim\s+"([^"]*)"\s*,?\s*(-?\d+)', line)
            base, frame = m.group(1), int(m.group(2))
        elif cmd == "campos":
            state["pos"] = [float(v) for v in args[:3]]
        elif cmd in ("camh", "camp", "camb"):
            state[cmd[-1]] = float(args[0])
        elif cmd == "zoom":
            state["zoom"] = float(args[0])
        elif cmd == "sundir":
            state["sun"] = [float(v) for v in args[:2]]
        elif cmd == "frend":
            out.append((base, frame, dict(state)))
            frame += 1
    return out


def main(argv):
    opts = parse_args(argv)
    world = {}
    with open(opts["-w"]) as f:
        for line in f:
            if "=" in line:
                k, v = line.split("=", 1)
                world[k.strip()] = v.strip()
    print(f"fake terragen: world {opts['-w']}, terrain {opts['-t']}, script {opts['-s']}, frames {opts['frames']}")
    if not os.path.exists(opts["-t"]) or open(opts["-t"], "rb").read(16)[:8] != b"TERRAGEN":
        print("not a Terragen terrain", file=sys.stderr)
        return 4
    mode = world.get("mode", "ok")
    if mode == "fail":
        print("fake terragen: something went wrong", file=sys.stderr)
        return 3
    if mode == "hang":
        pids = [os.getpid()]
        if world.get("spawn"):
            child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
            pids.append(child.pid)
        with open(world["pidfile"], "w") as f:
            json.dump(pids, f)
        time.sleep(600)
        return 0
    if mode == "nothing":
        return 0
    w, h = (int(v) for v in world.get("size", "64 32").split())
    import numpy as np
    import OpenImageIO as oiio

    for base, frame, cam in run_script(opts["-s"]):
        if opts["frames"] != "all" and int(opts["frames"]) != frame:
            continue
        path = f"{base}{frame:04d}.bmp"
        if mode == "garbage":
            with open(path, "wb") as f:
                f.write(b"BM not really")
            continue
        # a recognisable picture: a left-to-right ramp in red, a top-to-bottom ramp in green
        img = np.zeros((h, w, 3), np.uint8)
        img[..., 0] = (np.arange(w) * 255 // max(w - 1, 1))[None, :]
        img[..., 1] = (np.arange(h) * 255 // max(h - 1, 1))[:, None]
        img[..., 2] = frame % 256
        spec = oiio.ImageSpec(w, h, 3, oiio.UINT8)
        out = oiio.ImageOutput.create(path)
        out.open(path, spec)
        out.write_image(img)
        out.close()
        with open(path + ".json", "w") as f:
            json.dump({"frame": frame, **cam}, f)
        print(f"fake terragen: wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
