"""What the cluster benchmark scripts share: scene cameras and a panning path through them,
a fresh run folder with a token, result rows kept as JSON lines, the options for results and
the loop that runs each measurement and keeps its row.
"""
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PATH_FPS = 30.0


def pan_path(camera, frames, out_dir):
    """Writes a camera path (the master's keyframe format) that swings the view +-8 degrees
    about the up axis through the scene's eye; returns its path inside the container."""
    eye, look, up = camera["eye"], camera["look_at"], camera.get("up", [0.0, 1.0, 0.0])
    d = [look[i] - eye[i] for i in range(3)]
    n = math.sqrt(sum(u * u for u in up))
    k = [u / n for u in up]
    lines = ["# time ex ey ez lx ly lz ux uy uz fov_deg: a pan about the eye"]
    for t in range(int(frames / PATH_FPS) + 2):
        a = math.radians(8.0) * math.sin(t)
        c, s_ = math.cos(a), math.sin(a)
        kd = sum(k[i] * d[i] for i in range(3))
        kxd = [k[1] * d[2] - k[2] * d[1], k[2] * d[0] - k[0] * d[2], k[0] * d[1] - k[1] * d[0]]
        r = [d[i] * c + kxd[i] * s_ + k[i] * kd * (1 - c) for i in range(3)]  # Rodrigues
        lines.append(" ".join(str(v) for v in [t, *eye, *[eye[i] + r[i] for i in range(3)], *up, camera["fov_y_deg"]]))
    with open(os.path.join(out_dir, "pan.path"), "w") as f:
        f.write("\n".join(lines) + "\n")
    return "/out/pan.path"


def run_dir(prefix):
    """A fresh folder under target/ for one run, holding a strong token in a file only its owner
    reads; returns (folder, token file)."""
    out_dir = tempfile.mkdtemp(prefix=prefix, dir=os.path.join(ROOT, "target"))
    token = os.path.join(out_dir, "token")
    with open(os.open(token, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600), "w") as f:
        f.write(os.urandom(32).hex() + "\n")
    return out_dir, token


def manifest_cameras(scenes_dir):
    """Each entry of SCENES_DIR/scenes.toml with a camera: name -> camera ({} without a manifest)."""
    import tomllib

    manifest = os.path.join(scenes_dir, "scenes.toml")
    if not os.path.exists(manifest):
        return {}
    with open(manifest, "rb") as f:
        return {e["name"]: e["camera"] for e in tomllib.load(f).get("scene", []) if "camera" in e}


def read_rows(path):
    """The result rows of a JSON lines file."""
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def keep_row(row, rows, json_path):
    """Prints a run's row, keeps it, and appends it to the JSON lines file when one is named."""
    print(json.dumps(row), flush=True)
    rows.append(row)
    if json_path:
        with open(json_path, "a") as f:
            f.write(json.dumps(row) + "\n")


# The master's once-a-second line: "fps=12.3 wire_mb_s=4.56 raw_mb_s=... (more fields)".
STATS_LINE = re.compile(r"\bfps=([\d.]+) wire_mb_s=([\d.]+)")


def steady_wire_mb_s(log):
    """Median of the master's once-a-second wire MB/s while frames flowed (fps > 0: not while the
    workers were still loading the scene), without the first and last such second (partial)."""
    samples = [float(m.group(2)) for m in STATS_LINE.finditer(log) if float(m.group(1)) > 0]
    if len(samples) > 2:
        samples = samples[1:-1]
    return statistics.median(samples) if samples else None


def result_options(p):
    """Adds --json and --table, the options every script's results take."""
    p.add_argument("--json", help="append result rows to this file (JSON lines)")
    p.add_argument("--table", help="print the Markdown table of a results file and exit")


def parse_args(p, table):
    """Parses the command line; with --table prints `table` of that results file and exits.
    SCENES_DIR is made absolute (containers mount it)."""
    a = p.parse_args()
    if a.table:
        print(table(read_rows(a.table)))
        sys.exit(0)
    a.scenes_dir = os.path.abspath(a.scenes_dir)
    return a


def keep_rows(runs, json_path):
    """Runs each `(label, run)` of `runs` and keeps the row it returns (see `keep_row`); a run
    that fails is reported and skipped. Returns the rows."""
    rows = []
    for label, run in runs:
        try:
            row = run()
        except subprocess.CalledProcessError as e:
            print(f"run {label} failed: {e.cmd}: {e.stderr}", file=sys.stderr)
            continue
        except RuntimeError as e:
            print(f"run {label} failed: {e}", file=sys.stderr)
            continue
        keep_row(row, rows, json_path)
    return rows
