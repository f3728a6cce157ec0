#!/usr/bin/env python3
"""Writes a scene of many separate dragons (the shared dragon, 871k triangles a copy) as a
manifest of placed meshes: ten copies make 8.7 million triangles, the paper's Soda Hall size.

A manifest's files must lie under its own folder, so the dragon is hard-linked into OUT (copied
where a link cannot be made; never commit it: its licence is the scan repository's):

  python3 bench/compose_dragons.py --scenes-dir ../shared/scenes --out target/dragons --copies 10
  rtrt-worker render --scene target/dragons/scenes.toml:dragons --width 512 --height 512 --out d.png
"""
import argparse
import math
import os
import shutil


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes-dir", required=True, help="folder holding dragon/dragon.obj")
    ap.add_argument("--out", required=True, help="folder to write scenes.toml and the dragon into")
    ap.add_argument("--copies", type=int, default=10)
    a = ap.parse_args()
    if not 1 <= a.copies <= 1024:
        ap.error("--copies must be between 1 and 1024 (a manifest entry's limit)")
    src = os.path.join(a.scenes_dir, "dragon", "dragon.obj")
    dst = os.path.join(a.out, "dragon", "dragon.obj")
    os.makedirs(os.path.dirname(dst), exist_ok=True)
    if not os.path.exists(dst):
        try:
            os.link(src, dst)
        except OSError:
            shutil.copyfile(src, dst)

    # A grid of columns 0.25 apart (a dragon is 0.2 long), each copy turned a little more.
    cols = math.ceil(math.sqrt(a.copies * 2))
    rows = math.ceil(a.copies / cols)
    meshes = []
    for k in range(a.copies):
        x = (k % cols - (cols - 1) / 2) * 0.25
        z = -(k // cols) * 0.22
        extra = ""
        if k % 5 == 2:
            extra = ", material = { diffuse = [0.2, 0.2, 0.25], specular = [0.8, 0.8, 0.8], shininess = 60.0, reflectivity = 0.6 }"
        elif k % 5 == 4:
            extra = ", material = { diffuse = [0.8, 0.25, 0.1] }"
        meshes.append(f'  {{ file = "dragon/dragon.obj", translate = [{x:.3f}, 0.0, {z:.3f}], rotate = [0.0, {(k * 37) % 360}.0, 0.0]{extra} }},')
    width = cols * 0.25
    depth = rows * 0.22
    eye_z = 0.2 + 0.75 * width
    with open(os.path.join(a.out, "scenes.toml"), "w") as f:
        f.write(f"""# {a.copies} separate copies of the shared dragon (bench/compose_dragons.py).
[[scene]]
name = "dragons"
camera = {{ eye = [0.0, {0.15 + 0.6 * width:.3f}, {eye_z:.3f}], look_at = [0.0, 0.12, {-depth / 2:.3f}], up = [0.0, 1.0, 0.0], fov_y_deg = 45.0 }}
lights = [ {{ position = [0.6, 1.2, 1.2], intensity = [1.6, 1.6, 1.6] }}, {{ position = [-1.0, 0.6, 0.5], intensity = [0.4, 0.4, 0.4] }} ]
meshes = [
""" + "\n".join(meshes) + "\n]\n")
    print(os.path.join(a.out, "scenes.toml") + ":dragons")


if __name__ == "__main__":
    main()
