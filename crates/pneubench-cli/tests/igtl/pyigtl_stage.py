"""pyigtl 0.3.4 (a client pneubench did not write) drives the three-axis stage of
examples/stage_three_axis.toml through `pneubench igtl`.

    python pyigtl_stage.py HOST PORT

Sends a TRANSFORM 40 mm away on a diagonal from the start (20, 20, 20) mm, waits for the
StageState STATUS `reached`, and checks from it that every axis ended within 0.1 mm and that the
axes arrived within 20 ms of each other plus one poll period (the bridge sees each axis's
arrival at its polls, 100 Hz here: 10 ms); checks the streamed pose (the stage's combined
TRANSFORM) is within 0.1 mm of the target on every axis; then a target outside the z axis's
workspace, refused naming z with the stage left where it was, and a second target back on the
diagonal as a POSITION. Prints one line per check; exits 1 on the first failure.

STATUS is read with the class written from the protocol document (see pyigtl_client.py).
"""
import math
import re
import sys
import time

import numpy as np
import pyigtl

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from pyigtl_client import StatusMessage, fail, wait  # noqa: E402,F401  (registers STATUS)

BAND_MM = 0.1
POLL_S = 0.010
SPREAD_S = 0.020


def pose_mm(client):
    message = wait(client, "StagePose", lambda m: m.message_type == "TRANSFORM", "pose")
    return np.array(message.matrix[:3, 3], dtype=float)


def reply(client, device):
    return wait(client, device, lambda m: m.message_type == "STATUS", "STATUS reply", 10.0)


def numbers(text, label):
    found = re.search(label + r" \(([^)]*)\)", text)
    if not found:
        fail(f"no '{label} (...)' in {text!r}")
    return [float(v) for v in found.group(1).split(",")]


def reach(client, target, send):
    send()
    answer = reply(client, "Target")
    if answer.code != 1:
        fail(f"target {target} refused: {answer.code} {answer.status_message}")
    wait(client, "StageState", lambda m: m.message_type == "STATUS" and m.error_name == "moving",
         f"'moving' for {target}", 5.0)
    reached = wait(client, "StageState",
                   lambda m: m.message_type == "STATUS" and m.error_name == "reached",
                   f"'reached' for {target}")
    text = reached.status_message
    errors = numbers(text, "errors")
    arrivals = numbers(text, "arrived at")
    spread = max(arrivals) - min(arrivals)
    if max(errors) > BAND_MM:
        fail(f"an axis ended outside the band: {text}")
    if spread > SPREAD_S + POLL_S:
        fail(f"arrivals {arrivals} s spread {spread * 1e3:.0f} ms: {text}")
    worst = np.zeros(3)
    for _ in range(5):
        worst = np.maximum(worst, np.abs(pose_mm(client) - np.array(target)))
    if worst.max() > BAND_MM:
        fail(f"pose {worst} mm from the target {target}")
    print(f"reached {target}: pose within {np.round(worst, 4).tolist()} mm per axis; "
          f"arrivals {arrivals} s (spread {spread * 1e3:.0f} ms); {answer.status_message}",
          flush=True)
    return errors, spread


def main():
    host, port = sys.argv[1], int(sys.argv[2])
    client = pyigtl.OpenIGTLinkClient(host=host, port=port)
    state = wait(client, "StageState", lambda m: m.message_type == "STATUS", "state")
    print(f"connected; state {state.error_name}: {state.status_message}", flush=True)
    start = pose_mm(client)
    if np.abs(start - 20.0).max() > 0.05:
        fail(f"the stage starts at {start}, not (20, 20, 20) mm")
    print(f"pose streams: stage at {np.round(start, 3).tolist()} mm", flush=True)

    def transform(p):
        matrix = np.eye(4)
        matrix[:3, 3] = p
        return lambda: client.send_message(
            pyigtl.TransformMessage(matrix, device_name="Target"), wait=True)

    diagonal = [36.0, 44.0, 20.0 + math.sqrt(768.0)]
    errors, spread = reach(client, diagonal, transform(diagonal))

    held = pose_mm(client)
    transform([40.0, 40.0, 105.0])()
    refused = reply(client, "Target")
    if refused.code != 8 or "on z" not in refused.status_message:
        fail(f"a target outside z's workspace got {refused.code} {refused.status_message}")
    time.sleep(0.5)
    if np.abs(pose_mm(client) - held).max() > BAND_MM:
        fail("the stage moved after a refused target")
    print(f"refused (40, 40, 105) (code {refused.code}): {refused.status_message}", flush=True)

    back = [28.0, 32.0, 33.8564]
    reach(client, back, lambda: client.send_message(
        pyigtl.PositionMessage(back, [0.0, 0.0, 0.0, 1.0], device_name="Target"), wait=True))
    print(f"diagonal: final errors {errors} mm, arrival spread {spread * 1e3:.0f} ms", flush=True)
    client.stop()


if __name__ == "__main__":
    main()
