#!/usr/bin/env python3
"""Independent peer: a minimal vehicle mission service written with pymavlink, for
testing mavplan's upload and download against code that is not ours.

Usage: mission_vehicle.py --firmware px4|ardupilot --seconds N --dump FILE [--corrupt-seq N]

Listens on udpin:127.0.0.1:<free port> and prints "PORT <n>" on stdout. Sends a 1 Hz
heartbeat (autopilot 12 for px4, 3 for ardupilot), answers MISSION_COUNT by asking for
each item with MISSION_REQUEST_INT (re-asking after 0.5 s), answers
MISSION_REQUEST_LIST / MISSION_REQUEST_INT / MISSION_REQUEST, and MISSION_CLEAR_ALL.
Keeps the mission, fence and rally lists apart by mission_type (MAVLink 2), as the
mission protocol says. After every completed upload or clear it writes the mission
it holds to FILE as JSON, the fence to FILE.fence and the rally points to FILE.rally,
each row also naming its command, frame and mission_type as pymavlink's own MAVLink
definitions name them.
Exit 2 if pymavlink is missing.
"""
import argparse
import json
import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
try:
    from pymavlink import mavutil
except ImportError as e:
    print(f"pymavlink is not installed ({e}); pip install pymavlink", file=sys.stderr)
    sys.exit(2)


def num(v):
    v = float(v)
    return None if math.isnan(v) else v


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--firmware", choices=["px4", "ardupilot"], required=True)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--dump", required=True)
    ap.add_argument("--corrupt-seq", type=int, default=-1,
                    help="store this item 1 m higher than sent (to test verify)")
    a = ap.parse_args()

    m = mavutil.mavlink_connection(
        "udpin:127.0.0.1:0", source_system=1, source_component=1, dialect="ardupilotmega"
    )
    print(f"PORT {m.port.getsockname()[1]}", flush=True)
    mav = mavutil.mavlink
    autopilot = mav.MAV_AUTOPILOT_PX4 if a.firmware == "px4" else mav.MAV_AUTOPILOT_ARDUPILOTMEGA

    lists = {0: [], 1: [], 2: []}  # mission_type -> list of MISSION_ITEM_INT messages
    upload = None  # dict(count, got, gcs, last_req, type)
    end = time.time() + a.seconds
    next_hb = 0.0
    names = {0: a.dump, 1: a.dump + ".fence", 2: a.dump + ".rally"}

    def name(enum, v):
        e = mav.enums[enum].get(v)
        return e.name if e is not None else None

    def dump(mt):
        rows = [
            {
                "seq": i,
                "command": it.command,
                "command_name": name("MAV_CMD", it.command),
                "frame": it.frame,
                "frame_name": name("MAV_FRAME", it.frame),
                "mission_type_name": name("MAV_MISSION_TYPE", it.mission_type),
                "params": [num(it.param1), num(it.param2), num(it.param3), num(it.param4)],
                "x": it.x,
                "y": it.y,
                "z": num(it.z),
                "autocontinue": it.autocontinue,
            }
            for i, it in enumerate(lists[mt])
        ]
        tmp = names[mt] + ".tmp"
        with open(tmp, "w") as f:
            json.dump(rows, f)
        os.replace(tmp, names[mt])

    for mt in lists:
        dump(mt)
    while time.time() < end:
        now = time.time()
        if now >= next_hb:
            m.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, autopilot, 0, 0, mav.MAV_STATE_STANDBY)
            next_hb = now + 1.0
        if upload and now - upload["last_req"] > 0.5:
            m.mav.mission_request_int_send(
                upload["gcs"][0], upload["gcs"][1], len(upload["got"]), upload["type"]
            )
            upload["last_req"] = now
        msg = m.recv_match(blocking=True, timeout=0.05)
        if msg is None:
            continue
        t = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if getattr(msg, "target_system", 1) not in (0, 1):
            continue
        mt = getattr(msg, "mission_type", 0)
        if mt not in lists:
            continue
        if t == "MISSION_COUNT":
            if msg.count == 0:
                lists[mt] = []
                upload = None
                m.mav.mission_ack_send(src[0], src[1], mav.MAV_MISSION_ACCEPTED, mt)
                dump(mt)
                continue
            upload = {"count": msg.count, "got": [], "gcs": src, "last_req": now, "type": mt}
            m.mav.mission_request_int_send(src[0], src[1], 0, mt)
        elif t == "MISSION_ITEM_INT" and upload and upload["type"] == mt:
            if msg.seq == len(upload["got"]):
                if msg.seq == a.corrupt_seq and mt == 0:
                    msg.z += 1.0
                upload["got"].append(msg)
            if len(upload["got"]) == upload["count"]:
                lists[mt] = upload["got"]
                upload = None
                m.mav.mission_ack_send(src[0], src[1], mav.MAV_MISSION_ACCEPTED, mt)
                dump(mt)
            else:
                m.mav.mission_request_int_send(src[0], src[1], len(upload["got"]), mt)
                upload["last_req"] = now
        elif t == "MISSION_REQUEST_LIST":
            m.mav.mission_count_send(src[0], src[1], len(lists[mt]), mt)
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if msg.seq < len(lists[mt]):
                it = lists[mt][msg.seq]
                m.mav.mission_item_int_send(
                    src[0], src[1], msg.seq, it.frame, it.command, 0, it.autocontinue,
                    it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, mt,
                )
        elif t == "MISSION_CLEAR_ALL":
            lists[mt] = []
            upload = None
            m.mav.mission_ack_send(src[0], src[1], mav.MAV_MISSION_ACCEPTED, mt)
            dump(mt)


if __name__ == "__main__":
    main()
