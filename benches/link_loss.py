#!/usr/bin/env python3
"""Upload + read-back of a 200-item mission by `mavplan upload` against
`mavplan sim-vehicle --loss P --seed S`, beside the same upload by a pymavlink ground
station against a fresh vehicle with the same loss and seed, at several loss rates.

Usage: benches/link_loss.py [--mavplan target/release/mavplan] [--items 200]
                            [--losses 0,0.1,0.3,0.5] [--seed 1] [--firmware ardupilot]
                            [--pymavlink-limit 420]

The pymavlink station is the simple one QGC-era tools implement: it answers each
request with the item, resends MISSION_COUNT or its last item after 1 s without an
answer, ends on the final MISSION_ACK (an INVALID_SEQUENCE ack does not end
ArduPilot's upload, so it goes on) and reads nothing back. Its run is cut off after
--pymavlink-limit seconds. Prints a Markdown table: the time of our upload and
read-back (as `--json` reports it: from MISSION_COUNT to the read-back's last item;
the whole command, with the ~1 s vehicle discovery, beside it), of pymavlink's
upload alone (from its MISSION_COUNT to the final ACK), and their ratio.
Wall times on a shared machine vary by some percent; the ratios are what to compare.
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

os.environ["MAVLINK20"] = "1"


def waypoints_file(path, n):
    # Mission Planner's text format: item 0 is home, then n - 1 waypoints relative to
    # home, so the vehicle gets n items (ArduPilot numbering).
    lines = ["QGC WPL 110", "0\t1\t0\t16\t0\t0\t0\t0\t47.3977420\t8.5455940\t488.0\t1"]
    for i in range(1, n):
        lines.append(
            f"{i}\t0\t3\t16\t0\t0\t0\t0\t{47.3977420 + i * 1e-4:.7f}\t{8.5455940 + i * 7e-5:.7f}\t{20 + i * 0.5:.2f}\t1"
        )
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def start_sim(mavplan, firmware, loss, seed):
    p = subprocess.Popen(
        [mavplan, "sim-vehicle", "--listen", "udpin:127.0.0.1:0", "--firmware", firmware,
         "--loss", str(loss), "--seed", str(seed), "--seconds", "3600"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )
    line = p.stderr.readline()
    m = re.search(r"listening on udpin:127\.0\.0\.1:(\d+)", line)
    if not m:
        p.kill()
        sys.exit(f"sim-vehicle did not start: {line}")
    return p, int(m.group(1))


def stop(p):
    p.terminate()
    try:
        p.wait(timeout=5)
    except subprocess.TimeoutExpired:
        p.kill()


def ours(mavplan, path, port):
    t0 = time.monotonic()
    o = subprocess.run(
        [mavplan, "upload", path, "--link", f"udpout:127.0.0.1:{port}", "--json", "--quiet",
         "--timeout", "30"],
        capture_output=True, text=True,
    )
    dt = time.monotonic() - t0
    try:
        j = json.loads(o.stdout)
    except ValueError:
        j = {"result": "no report", "error": o.stderr.strip().splitlines()[-1:]}
    return dt, o.returncode, j


def pymavlink_upload(port, n, limit):
    from pymavlink import mavutil

    mav = mavutil.mavlink
    m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=254,
                                   source_component=190, dialect="ardupilotmega")
    t0 = time.monotonic()
    deadline = t0 + limit
    hb = None
    while hb is None and time.monotonic() < deadline:
        m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
    if hb is None:
        return None, "no heartbeat"
    t0 = time.monotonic()  # time the upload, not discovery
    ts, tc = hb.get_srcSystem(), hb.get_srcComponent()

    def send_item(seq):
        if seq == 0:
            x, y, z, frame = 473977420, 85455940, 488.0, 0
        else:
            x, y, z, frame = 473977420 + seq * 1000, 85455940 + seq * 700, 20 + seq * 0.5, 6
        m.mav.mission_item_int_send(ts, tc, seq, frame, 16, 0, 1, 0, 0, 0, 0, x, y, z, 0)

    m.mav.mission_count_send(ts, tc, n, 0)
    last, last_seq = time.monotonic(), None
    next_hb = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        if time.monotonic() >= next_hb:
            m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            next_hb += 1.0
        msg = m.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"],
                           blocking=True, timeout=0.1)
        if msg is None:
            if time.monotonic() - last > 1.0:
                if last_seq is None:
                    m.mav.mission_count_send(ts, tc, n, 0)
                else:
                    send_item(last_seq)
                last = time.monotonic()
            continue
        if msg.get_type() == "MISSION_ACK":
            if msg.type == mav.MAV_MISSION_INVALID_SEQUENCE:
                continue
            dt = time.monotonic() - t0
            ok = msg.type == mav.MAV_MISSION_ACCEPTED
            return dt, "accepted" if ok else f"ack {msg.type}"
        if msg.seq < n:
            send_item(msg.seq)
            last_seq, last = msg.seq, time.monotonic()
    return None, f"not finished in {limit:.0f} s"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mavplan", default="target/release/mavplan")
    ap.add_argument("--items", type=int, default=200)
    ap.add_argument("--losses", default="0,0.1,0.3,0.5")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--firmware", default="ardupilot", choices=["ardupilot", "px4"])
    ap.add_argument("--pymavlink-limit", type=float, default=420.0)
    a = ap.parse_args()
    try:
        import pymavlink  # noqa: F401
    except ImportError:
        sys.exit("pymavlink is not installed; pip install pymavlink")
    d = tempfile.mkdtemp()
    path = os.path.join(d, "bench.waypoints")
    waypoints_file(path, a.items)
    rows = []
    for loss in [float(x) for x in a.losses.split(",")]:
        sim, port = start_sim(a.mavplan, a.firmware, loss, a.seed)
        t_ours, code, j = ours(a.mavplan, path, port)
        stop(sim)
        lists = j.get("lists") or [{}]
        up, rb = lists[0].get("upload", {}), lists[0].get("read_back", {})
        sim, port = start_sim(a.mavplan, a.firmware, loss, a.seed)
        t_py, py_result = pymavlink_upload(port, a.items, a.pymavlink_limit)
        stop(sim)
        rows.append((loss, t_ours, code, j.get("result"), up, rb, t_py, py_result))
        print(f"loss {loss}: ours {t_ours:.1f} s exit {code} {j.get('result')}; "
              f"pymavlink {t_py if t_py is None else round(t_py, 1)} s {py_result}",
              file=sys.stderr, flush=True)
    print("| loss each way | mavplan upload + read-back (whole command) | result | "
          "retries (up / read) | measured RTT | pymavlink upload only | ours / pymavlink |")
    print("|---|---|---|---|---|---|---|")
    for loss, t_cmd, code, result, up, rb, t_py, py_result in rows:
        t_ours = (up.get("elapsed_ms", 0) + rb.get("elapsed_ms", 0)) / 1e3
        if code != 0:
            ratio, py = "-", (f"{t_py:.2f} s ({py_result})" if t_py else
                              f"> {a.pymavlink_limit:.0f} s ({py_result})")
        elif t_py:
            ratio, py = f"{t_ours / t_py:.3f}", f"{t_py:.2f} s ({py_result})"
        else:
            ratio = f"< {t_ours / a.pymavlink_limit:.3f}"
            py = f"> {a.pymavlink_limit:.0f} s ({py_result})"
        rtt = up.get("rtt_ms")
        print(f"| {loss * 100:.0f} % | {t_ours:.2f} s ({t_cmd:.1f} s) | {result} (exit {code}) | "
              f"{up.get('retries', '-')} / {rb.get('retries', '-')} | "
              f"{'-' if rtt is None else f'{rtt:.1f} ms'} | {py} | {ratio} |")


if __name__ == "__main__":
    main()
