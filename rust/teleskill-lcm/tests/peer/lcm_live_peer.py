"""The Python `lcm` side of teleskill's live and log tests (run inside the test's network namespace).

usage:
  lcm_live_peer.py GEN_PY_DIR sub COUNT TIMEOUT_S     subscribe to every channel; print READY, then one
                                                     `MSG channel type dump` line per message; then the
                                                     LC02/LC03 datagram counts seen on the default group
  lcm_live_peer.py GEN_PY_DIR pub N_PER_TYPE SEED     build N random messages per type, wait for GO on stdin,
                                                     publish each on channel PY_<type>, print their dumps
  lcm_live_peer.py GEN_PY_DIR big BYTES               publish one joint_torque_command_t of about BYTES bytes
  lcm_live_peer.py GEN_PY_DIR eventlog PATH           read a log with lcm.EventLog, print every event
"""
import os
import random
import socket
import struct
import sys
import time

import lcm

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from lcm_values import build, dump_obj, fingerprint_map, load_types  # noqa: E402

GEN, MODE = sys.argv[1], sys.argv[2]
TYPES = load_types(GEN, "teleskill")
BY_FP = fingerprint_map(TYPES)
GROUP, PORT = "239.255.76.67", 7667


def line_for(channel, data):
    cls = BY_FP.get(data[:8])
    if cls is None:
        return f"MSG {channel} ? undecodable"
    return f"MSG {channel} teleskill.{cls.__name__} {';'.join(dump_obj(cls.decode(data)))}"


def raw_listener():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    s.bind(("", PORT))
    s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, struct.pack("4s4s", socket.inet_aton(GROUP), socket.inet_aton("127.0.0.1")))
    s.setblocking(False)
    return s


def main():
    if MODE == "sub":
        count, timeout = int(sys.argv[3]), float(sys.argv[4])
        lc = lcm.LCM()
        raw = raw_listener()
        got = []
        lc.subscribe(".*", lambda ch, data: got.append(line_for(ch, data)))
        print("READY", flush=True)
        magic = {b"LC02": 0, b"LC03": 0}
        end = time.time() + timeout
        while len(got) < count and time.time() < end:
            lc.handle_timeout(50)
            while True:
                try:
                    pkt = raw.recv(70000)
                except BlockingIOError:
                    break
                magic[pkt[:4]] = magic.get(pkt[:4], 0) + 1
        for line in got:
            print(line)
        print(f"DATAGRAMS LC02={magic[b'LC02']} LC03={magic[b'LC03']}", flush=True)
    elif MODE == "pub":
        n, seed = int(sys.argv[3]), int(sys.argv[4])
        rng = random.Random(seed)
        msgs = []
        for cls in TYPES:
            for i in range(n):
                msg, values = build(cls, rng, "random" if i else "max")
                msgs.append((f"PY_{cls.__name__}", msg))
        lc = lcm.LCM()
        print("READY", flush=True)
        assert sys.stdin.readline().strip() == "GO"
        for ch, msg in msgs:
            lc.publish(ch, msg.encode())
            time.sleep(0.002)
        for ch, msg in msgs:
            print(line_for(ch, msg.encode()))
        print("DONE", flush=True)
    elif MODE == "big":
        cls = BY_FP[[k for k, c in BY_FP.items() if c.__name__ == "joint_torque_command_t"][0]]
        m = cls()
        m.num_joints = int(sys.argv[3]) // 8
        m.tau_d = [float(i) * 0.5 for i in range(m.num_joints)]
        lc = lcm.LCM()
        print("READY", flush=True)
        assert sys.stdin.readline().strip() == "GO"
        lc.publish("PY_BIG", m.encode())
        print(line_for("PY_BIG", m.encode()))
        print("DONE", flush=True)
    elif MODE == "frag":
        # hand-made LC03 fragments (lcm udpm_util.h: magic, seqno, msg size, fragment offset, fragment no,
        # fragment count; the channel + NUL only in fragment 0) in the orders given as arguments
        cls = BY_FP[[k for k, c in BY_FP.items() if c.__name__ == "joint_torque_command_t"][0]]
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
        tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        print("READY", flush=True)
        assert sys.stdin.readline().strip() == "GO"
        for seq, spec in enumerate(sys.argv[3:]):
            channel, order = spec.split("=")
            m = cls()
            m.num_joints = 18_000
            m.tau_d = [seq + i * 0.25 for i in range(m.num_joints)]
            data = m.encode()
            chunk = 60_000
            pieces = [data[i:i + chunk] for i in range(0, len(data), chunk)]
            for k in [int(x) for x in order.split(",")]:
                head = struct.pack(">4sIIIHH", b"LC03", 1000 + seq, len(data), k * chunk, k, len(pieces))
                body = (channel.encode() + b"\0" if k == 0 else b"") + pieces[k]
                tx.sendto(head + body, (GROUP, PORT))
                time.sleep(0.002)
            print(line_for(channel, data), flush=True)
            time.sleep(0.05)
        print("DONE", flush=True)
    elif MODE == "eventlog":
        log = lcm.EventLog(sys.argv[3], "r")
        for ev in log:
            print(f"EVENT {ev.eventnum} {ev.timestamp} " + line_for(ev.channel, ev.data))
    else:
        raise SystemExit(f"unknown mode {MODE}")


main()
