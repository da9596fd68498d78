"""The Python client against a running daemon: the ctypes frames match docs/wire.md, every
call works against ``ffd serve`` on a lockstep ``ffd sim``, an error is typed, and the
daemon's MCAP recording opens with the ``mcap`` package with the expected channels.

    python clients/python/test_client.py PATH/TO/ffd

Exit 0 on success. The daemon and simulator run under a private prefix and are stopped on
every exit path.
"""

import ctypes
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)

import ffhand_client as ff  # noqa: E402


def check_layouts():
    doc = open(os.path.join(ROOT, "docs", "wire.md"), encoding="utf-8").read()
    sizes = {m.group(1): int(m.group(2)) for m in re.finditer(r"^### `(\w+)` \((\d+) bytes\)", doc, re.M)}
    for cls in (ff.LoopStats, ff.HandState, ff.ControlRequest, ff.ControlResponse):
        assert ctypes.sizeof(cls) == sizes[cls.__name__], (cls.__name__, ctypes.sizeof(cls), sizes[cls.__name__])
        # Every field at the offset the document gives.
        section = doc.split("### `%s`" % cls.__name__, 1)[1].split("### ", 1)[0]
        offsets = {m.group(2): int(m.group(1)) for m in re.finditer(r"^\| (\d+) \| `(\w+)` \|", section, re.M)}
        for name, _ in cls._fields_:
            assert getattr(cls, name).offset == offsets[name], (cls.__name__, name)


def wait_for(pred, timeout_s, what):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            v = pred()
            if v:
                return v
        except (ff.Timeout, ConnectionError):
            pass
        time.sleep(0.05)
    raise AssertionError("never saw " + what)


def main():
    ffd = sys.argv[1]
    check_layouts()
    prefix = "ffpy_%d" % os.getpid()
    tmp = tempfile.mkdtemp(prefix="ffpy")
    recording = os.path.join(tmp, "run.mcap")
    config = os.path.join(tmp, "ffd.toml")
    with open(config, "w") as f:
        f.write('prefix = "%s"\nobjects = "%s"\n[bus]\ntimeout_s = 0.5\n[recording]\npath = "%s"\n'
                % (prefix, os.path.join(ROOT, "config", "objects"), recording))
    obj = os.path.join(ROOT, "config", "objects", "door_mirror.toml")
    children = []
    try:
        children.append(subprocess.Popen([ffd, "sim", "--lockstep", "--prefix", prefix, "--object", obj],
                                         stderr=subprocess.DEVNULL))
        daemon = subprocess.Popen([ffd, "serve", "--config", config], stderr=subprocess.PIPE)
        children.append(daemon)

        def connect():
            try:
                return ff.Client(prefix, timeout_s=10.0)
            except Exception:  # the daemon is still starting
                return None

        c = wait_for(connect, 30, "the daemon")
        assert ff.PHASES[c.ping().phase] == "idle"
        c.acquire_lease()
        plan = c.plan("door_mirror")
        assert plan.plan_id >= 1 and plan.d_min > 10.0, plan.d_min
        try:
            c.plan("no_such_part")
            raise AssertionError("an unknown object was planned")
        except ff.Rejected as e:
            assert e.status == 3 and "no_such_part" in e.message, e
        # Each refusal is counted once, by kind, with the last one named (docs/wire.md).
        r = c.ping().refusals
        assert r.by_status[3] == 1 and sum(r.by_status) == 1, list(r.by_status)
        assert (r.last_code, r.last_status, r.last_client_id) == (2, 3, c.client_id), r
        c.grasp(plan.plan_id)
        s = wait_for(lambda: (lambda s: s if s.phase >= 2 and s.phase != 6 else None)(c.state()), 60, "the approach")
        assert s.plan_id == plan.plan_id
        c.set_orientation((0.0, 9.0, 3.0))
        wait_for(lambda: list(c.state().gravity_hand_mps2) == [0.0, 9.0, 3.0], 30, "the new gravity")
        c.abort()
        wait_for(lambda: ff.PHASES[c.state().phase] == "fault", 30, "the abort")
        assert c.statistics().cycles > 100
        c.release_lease()
        c.close()
        daemon.send_signal(signal.SIGTERM)
        err = daemon.communicate(timeout=30)[1].decode()
        assert daemon.returncode == 0, err
        # The recording with the Python mcap package.
        from mcap.reader import make_reader

        counts = {}
        with open(recording, "rb") as f:
            for _schema, channel, _message in make_reader(f).iter_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
        ticks = counts["/bus/feedback"]
        assert ticks > 100 and counts["/bus/command"] == ticks and counts["/ffd/inputs"] == ticks, counts
        assert counts["/hand/joint_states"] == (ticks + 9) // 10, counts
        assert counts["/hand/plan"] == 1 and counts["/hand/phase"] >= 3, counts
        print("python client: ok (%d ticks recorded)" % ticks)
    finally:
        for p in children:
            if p.poll() is None:
                p.kill()
                p.wait()


if __name__ == "__main__":
    main()
