#!/usr/bin/env python3
"""Error of progressive anti-aliasing against a many-sample reference.

For each scene, renders `rtrt-worker render --spp N` for each N asked and
for the reference count, as binary PPM, and prints the RMSE (sRGB8 codes
over all channels) of each against the reference, as a Markdown table.

    bench/spp_rmse.py --worker target/release/rtrt-worker \
        --scenes ../shared/scenes/scenes.toml:conference,builtin:cornell \
        --spp 1,16,64 --reference 1024 --size 512
"""
import argparse
import math
import os
import subprocess
import tempfile


def read_ppm(path):
    """The RGB bytes of a binary PPM (P6) or of a PAM (P7) of RGB tuples."""
    with open(path, "rb") as f:
        data = f.read()
    if data.startswith(b"P7"):
        end = data.index(b"ENDHDR\n") + len(b"ENDHDR\n")
        head = data[:end].split()
        assert head[head.index(b"DEPTH") + 1] == b"3" and head[head.index(b"MAXVAL") + 1] == b"255", head
        return data[end:]
    # P6 <w> <h> <max>\n<bytes>: header fields separated by whitespace.
    fields, i = [], 0
    while len(fields) < 4:
        while data[i:i + 1].isspace():
            i += 1
        j = i
        while not data[j:j + 1].isspace():
            j += 1
        fields.append(data[i:j])
        i = j
    assert fields[0] == b"P6" and fields[3] == b"255", fields
    return data[i + 1:]


def render(worker, scene, spp, size, out):
    subprocess.run([worker, "render", "--scene", scene, "--spp", str(spp), "--width", str(size),
                    "--height", str(size), "--out", out], check=True, stdout=subprocess.DEVNULL)
    return read_ppm(out)


def rmse(a, b):
    assert len(a) == len(b)
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)) / len(a))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worker", default="target/release/rtrt-worker")
    p.add_argument("--scenes", required=True, help="comma-separated scene specs")
    p.add_argument("--spp", default="1,16,64", help="comma-separated sample counts to measure")
    p.add_argument("--reference", type=int, default=1024, help="samples per pixel of the reference")
    p.add_argument("--size", type=int, default=512)
    a = p.parse_args()
    counts = [int(s) for s in a.spp.split(",")]
    print("| scene | " + " | ".join(f"{n} spp" for n in counts) + " |")
    print("|---|" + "---:|" * len(counts))
    with tempfile.TemporaryDirectory() as d:
        for scene in a.scenes.split(","):
            ref = render(a.worker, scene, a.reference, a.size, os.path.join(d, "ref.ppm"))
            errs = [rmse(render(a.worker, scene, n, a.size, os.path.join(d, f"{n}.ppm")), ref) for n in counts]
            name = scene.rsplit(":", 1)[-1]
            print(f"| {name} | " + " | ".join(f"{e:.2f}" for e in errs) + " |", flush=True)


if __name__ == "__main__":
    main()
