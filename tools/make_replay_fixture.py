"""Makes crates/ffd/tests/fixtures/grasp-wire-v2.mcap: a small recording of `ffd serve` on a
lockstep bus — the door mirror planned, grasped until Hold, the hand turned (a gravity-following
re-solve), 0.3 s more, SIGTERM. Replay tests run every later binary on it: its commands must
come out bit for bit (a change of the controller's behaviour shows as a divergence).

Usage: python tools/make_replay_fixture.py PATH/TO/ffd OUT.mcap
(with the PyPI iceoryx2 of clients/python/requirements.txt).
"""
import os, signal, subprocess, sys, time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "clients", "python"))
import ffhand_client as ff  # noqa: E402

B = os.path.abspath(sys.argv[1])
out = os.path.abspath(sys.argv[2])
P = "fix%d" % os.getpid()
if os.path.exists(out): os.remove(out)
cfg = out + ".toml"
open(cfg, "w").write('prefix = "%s"\n[bus]\ntimeout_s = 1.0\n[recording]\npath = "%s"\ndecimation = 100\n' % (P, out))
srv = subprocess.Popen([B, "serve", "--config", cfg], cwd="/", stderr=subprocess.DEVNULL)
time.sleep(1.0)
c = ff.Client(prefix=P, client_id=77)
c.acquire_lease()
plan = c.plan("door_mirror")
# The part seated where the plan wants it (the arm brought the hand there).
seat = ["--seat-position-mm", ",".join(map(repr, plan.object_position_mm)),
        "--seat-rotation-wxyz", ",".join(map(repr, plan.object_rotation_wxyz))]
sim = subprocess.Popen([B, "sim", "--lockstep", "--prefix", P] + seat, cwd="/", stderr=subprocess.DEVNULL)
while c.state() is None: pass
c.grasp(plan.plan_id)
deadline = time.monotonic() + 120
while True:
    s = c.state()
    if s is not None and s.phase == 4: break
    if (s is not None and s.phase == 6) or time.monotonic() > deadline:
        srv.kill(); sim.kill(); sys.exit("no Hold")
c.set_orientation([0.0, 9.0, 3.0])
t0 = s.stamp_ns
while True:
    s = c.state()
    if s is not None and s.stamp_ns > t0 + 300_000_000: break
srv.send_signal(signal.SIGTERM); srv.wait(); sim.send_signal(signal.SIGTERM); sim.wait()
os.remove(cfg)
print(out, os.path.getsize(out), "bytes")
