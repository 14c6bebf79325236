"""The workspace's crate graph, checked from `cargo metadata`: only `models`
depends on burn, and every crate depends only on crates of a lower layer
(ARCHITECTURE.md, "Crates"). Exits 1 naming each violation."""
import json
import subprocess
import sys

# Layer of each workspace crate: a crate may depend on lower layers only.
LAYERS = {
    "common": 0,
    "frenet": 1,
    "scene": 2,
    "eval": 2,
    "synth": 3,
    "shift": 3,
    "prep": 3,
    "models": 4,
    "report": 4,
    "experiment": 5,
    "frenetshift": 6,
    "frenetshift-python": 6,
}

meta = json.loads(
    subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--no-deps", "--locked"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
)
problems = []
for package in meta["packages"]:
    name = package["name"]
    if name not in LAYERS:
        problems.append(f"{name}: a workspace crate without a layer in .ci/layers.py")
        continue
    for dep in package["dependencies"]:
        other = dep["name"]
        if other.startswith("burn") and name != "models":
            problems.append(f"{name} depends on {other}: only models may know burn")
        if dep["kind"] is None and other in LAYERS and LAYERS[other] >= LAYERS[name]:
            problems.append(
                f"{name} (layer {LAYERS[name]}) depends on {other} (layer {LAYERS[other]})"
            )
for p in problems:
    print(f"layers: {p}")
if problems:
    sys.exit(1)
print(f"layers: {len(meta['packages'])} crates, every dependency one way, burn only in models")
