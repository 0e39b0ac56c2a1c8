"""A real OpenIGTLink client pneubench did not write (pyigtl 0.3.4) against `pneubench igtl`.

    python pyigtl_client.py HOST PORT

Sends targets as TRANSFORM (with y and z set, which the one-axis stage ignores; one in header
version 2 with metadata, so that the replies and the pose come back in version 2) and as
POSITION, waits for the state STATUS `reached`, and checks the streamed pose is within 0.1 mm
of each target; then an out-of-workspace target and an unknown command, which must be refused
with STATUS errors and leave the stage where it was. Prints one line per check; exits 1 on the
first failure.

pyigtl 0.3.4 has no STATUS class (it drops STATUS messages as an unknown type), so this script
registers one written from the protocol document (Documents/Protocol/status.md: u16 code,
i64 sub-code, char[20] error name, message); pyigtl still reads the header and body. Its
POSITION is a 152-byte record per point (not the document's 28 bytes), which pneubench accepts
for this reason. pyigtl keeps only the latest message per device name, so the pose
(`StagePose`), the state (`StageState`) and the replies (under the request's device name) come
under different names.
"""
import struct
import sys
import time

import numpy as np
import pyigtl
from pyigtl import messages


class StatusMessage(messages.MessageBase):
    def __init__(self, timestamp=None, device_name=None):
        messages.MessageBase.__init__(self, timestamp=timestamp, device_name=device_name)
        self._message_type = "STATUS"
        self.code, self.subcode, self.error_name, self.status_message = 0, 0, "", ""
        self._valid_message = True

    def _unpack_content(self, content):
        self.code, self.subcode, name = struct.unpack("> H q 20s", content[:30])
        self.error_name = name.rstrip(b"\0").decode("ascii")
        self.status_message = content[30:].rstrip(b"\0").decode("utf8")


messages.message_type_to_class_constructor["STATUS"] = StatusMessage

BAND_MM = 0.1
TIMEOUT_S = 30.0


def fail(text):
    print("FAIL: " + text, flush=True)
    sys.exit(1)


def wait(client, device, accept, what, timeout=TIMEOUT_S):
    deadline = time.time() + timeout
    while time.time() < deadline:
        message = client.wait_for_message(device, timeout=0.5)
        if message is not None and accept(message):
            return message
    fail(f"no {what} from {device} within {timeout} s")


def pose_mm(client):
    message = wait(client, "StagePose", lambda m: m.message_type == "TRANSFORM", "pose")
    return float(message.matrix[0, 3])


def reply(client, device):
    return wait(client, device, lambda m: m.message_type == "STATUS", "STATUS reply", 10.0)


def reach(client, target_mm, send, version=1):
    send()
    answer = reply(client, "Target")
    if answer.code != 1:
        fail(f"target {target_mm} refused: {answer.code} {answer.status_message}")
    if answer.header_version != version:
        fail(f"a version {version} target answered in version {answer.header_version}")
    wait(client, "StageState", lambda m: m.message_type == "STATUS" and m.error_name == "moving",
         f"'moving' for {target_mm} mm", 5.0)
    wait(client, "StageState", lambda m: m.message_type == "STATUS" and m.error_name == "reached",
         f"'reached' for {target_mm} mm")
    worst = 0.0
    for _ in range(5):
        worst = max(worst, abs(pose_mm(client) - target_mm))
    if worst > BAND_MM:
        fail(f"pose {worst:.4f} mm from the target {target_mm} mm")
    print(f"reached {target_mm} mm: pose within {worst:.4f} mm (header version {version}; "
          f"{answer.status_message})", flush=True)
    return worst


def main():
    host, port = sys.argv[1], int(sys.argv[2])
    client = pyigtl.OpenIGTLinkClient(host=host, port=port)
    state = wait(client, "StageState", lambda m: m.message_type == "STATUS", "state")
    print(f"connected; state {state.error_name} (code {state.code}): {state.status_message}",
          flush=True)
    start = pose_mm(client)
    print(f"pose streams: axis at {start:.3f} mm", flush=True)

    def transform(x, y=7.0, z=-3.0, version=1):
        matrix = np.eye(4)
        matrix[:3, 3] = [x, y, z]
        message = pyigtl.TransformMessage(matrix, device_name="Target")
        if version == 2:
            message.header_version = 2
            message.metadata = {"Units": "mm", "Frame": "RAS"}
        return lambda: client.send_message(message, wait=True)

    def position(x):
        return lambda: client.send_message(
            pyigtl.PositionMessage([x, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], device_name="Target"),
            wait=True)

    errors = [reach(client, 50.0, transform(50.0)), reach(client, 20.0, transform(20.0, version=2), version=2),
              reach(client, 80.0, position(80.0))]

    held = pose_mm(client)
    transform(200.0)()
    refused = reply(client, "Target")
    if refused.code != 8 or "outside the workspace" not in refused.status_message:
        fail(f"an out-of-workspace target got {refused.code} {refused.status_message}")
    time.sleep(0.5)
    if abs(pose_mm(client) - held) > BAND_MM:
        fail("the stage moved after a refused target")
    print(f"refused 200 mm (code {refused.code}): {refused.status_message}", flush=True)

    client.send_message(pyigtl.StringMessage("dance", device_name="Command"), wait=True)
    unknown = reply(client, "Command")
    if unknown.code != 12:
        fail(f"an unknown command got {unknown.code} {unknown.status_message}")
    print(f"refused STRING 'dance' (code {unknown.code}): {unknown.status_message}", flush=True)

    client.send_message(pyigtl.StringMessage("stop", device_name="Command"), wait=True)
    stopped = reply(client, "Command")
    if stopped.code != 1:
        fail(f"STRING stop got {stopped.code} {stopped.status_message}")
    wait(client, "StageState", lambda m: m.message_type == "STATUS" and m.error_name == "stopped",
         "'stopped'")
    print("STRING stop: state stopped", flush=True)
    print(f"worst final error {max(errors):.4f} mm over {len(errors)} targets", flush=True)
    client.stop()


if __name__ == "__main__":
    main()
