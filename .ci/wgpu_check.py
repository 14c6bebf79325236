"""CI: a tiny HiVT and LaneGCN training step on wgpu's CPU adapter (Mesa's
lavapipe, a software Vulkan driver) against the CPU backend.

    python3 .ci/wgpu_check.py path/to/frenetshift   # built with --features wgpu

Both devices start from the same weights (drawn on the CPU, forked to the
device); the losses of the first and last timed step must agree within 1e-3
(relative, or absolute below 1). Prints one line per model and a
`test result:` line that CI's summary counts; exits 1 on a mismatch.
"""

import json
import subprocess
import sys


def losses(binary: str, model: str, device: str) -> dict:
    out = subprocess.run(
        [binary, "bench", "train", "--model", model, "--frame", "frenet", "--scenarios", "40",
         "--steps", "2", "--batch", "4", "--device", device, "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    report = json.loads(out)
    assert report["device"] == device, report["device"]
    return {part: report[part]["loss_first_last"] for part in ("timing", "baseline")}


def main() -> int:
    binary = sys.argv[1]
    passed = failed = 0
    for model in ("hivt", "lanegcn"):
        cpu, gpu = losses(binary, model, "cpu"), losses(binary, model, "wgpu-cpu")
        for part, name in (("timing", model), ("baseline", f"lstm-ed beside {model}")):
            worst = max(abs(a - b) / max(1.0, abs(a)) for a, b in zip(cpu[part], gpu[part]))
            ok = worst <= 1e-3
            passed, failed = passed + ok, failed + (not ok)
            print(f"{'ok  ' if ok else 'FAIL'} {name}: cpu losses {cpu[part]}, wgpu-cpu {gpu[part]}, "
                  f"largest difference {worst:.2e}")
    print(f"test result: {'ok' if not failed else 'FAILED'}. {passed} passed; {failed} failed; 0 ignored")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
