#!/usr/bin/env python3
"""A Foxglove WebSocket client, as a user's own tool would be one: connects
to a live view (`hil sim --live`, `hil board --live`), reads serverInfo and
the advertised channels, subscribes to the tick frames, the estimate's
pose and (from a simulated board) the truth's, and prints what it saw as JSON on stdout.

    foxglove_live.py ws://127.0.0.1:8765 [TICKS]

Written from the protocol's specification alone (github.com/foxglove/ws-protocol,
the subprotocol the official SDK serves as `foxglove.sdk.v1`): text frames
are JSON control messages (op serverInfo, advertise, ...); binary frames
whose first byte is 0x01 are MessageData: subscription id (u32 LE), log
time (u64 LE, ns), then the message (JSON for our /telemetry channels).
Needs the `websockets` package (ci/setup installs it)."""

import json
import struct
import sys
import time

from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
TICK_SUB, POSE_SUB, TRUTH_SUB = 1, 2, 3


def main():
    url = sys.argv[1]
    want = int(sys.argv[2]) if len(sys.argv) > 2 else 20
    deadline = time.monotonic() + 180.0
    server_info, channels, ticks, poses, truth_poses = None, [], [], 0, 0
    subscribed = False
    with connect(url, subprotocols=[SUBPROTOCOL], open_timeout=30, max_size=None) as ws:
        if ws.subprotocol != SUBPROTOCOL:
            sys.exit(f"{url}: the server chose subprotocol {ws.subprotocol!r}, not {SUBPROTOCOL}")
        while len(ticks) < want:
            if time.monotonic() > deadline:
                sys.exit(f"{url}: {len(ticks)} ticks of {want} in 180 s; channels: {channels}")
            try:
                msg = ws.recv(timeout=5)
            except TimeoutError:
                continue
            if isinstance(msg, str):
                v = json.loads(msg)
                if v.get("op") == "serverInfo":
                    server_info = v
                elif v.get("op") == "advertise":
                    channels.extend(v["channels"])
            elif msg[0] == 0x01:
                sub, ts = struct.unpack_from("<IQ", msg, 1)
                if sub == TICK_SUB:
                    tick = json.loads(msg[13:])
                    ticks.append([tick["seq"], ts])
                elif sub == POSE_SUB:
                    poses += 1
                elif sub == TRUTH_SUB:
                    truth_poses += 1
            if not subscribed:
                ids = {c["topic"]: c["id"] for c in channels}
                if "/telemetry/tick" in ids and "/foxglove/estimate/pose" in ids:
                    subs = [
                        {"id": TICK_SUB, "channelId": ids["/telemetry/tick"]},
                        {"id": POSE_SUB, "channelId": ids["/foxglove/estimate/pose"]},
                    ]
                    if "/foxglove/truth/pose" in ids:  # a simulated board's truth
                        subs.append({"id": TRUTH_SUB, "channelId": ids["/foxglove/truth/pose"]})
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    subscribed = True
    json.dump({
        "server_info": server_info,
        "channels": [{"topic": c["topic"], "schemaName": c["schemaName"], "encoding": c["encoding"]} for c in channels],
        "ticks": ticks,
        "poses": poses,
        "truth_poses": truth_poses,
    }, sys.stdout)


if __name__ == "__main__":
    main()
