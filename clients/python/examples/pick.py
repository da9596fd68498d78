"""Plan a grasp, execute it, watch the forces, release: ``python examples/pick.py [PREFIX]``
(a daemon must be running: ``ffd sim --lockstep --prefix P & ffd serve --prefix P``)."""

import math
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from ffhand_client import PHASES, Client  # noqa: E402


def main():
    prefix = sys.argv[1] if len(sys.argv) > 1 else "ffhand"
    with Client(prefix) as c:
        print("daemon phase:", PHASES[c.ping().phase])
        c.acquire_lease()
        plan = c.plan("door_mirror")
        print("plan %d: d_min %.2f N, xi %.1f N" % (plan.plan_id, plan.d_min, plan.xi))
        c.grasp(plan.plan_id)
        end = time.monotonic() + 10.0
        while time.monotonic() < end:
            s = c.state()
            forces = [math.sqrt(sum(x * x for x in f)) for f in s.force_mean_hand]
            print("%8.3f s %-9s |f| %s N, d_min %.2f N" % (s.stamp_ns * 1e-9, PHASES[s.phase],
                  " ".join("%5.1f" % f for f in forces), s.margin_min))
            if PHASES[s.phase] in ("hold", "fault"):
                break
            time.sleep(0.2)
        if PHASES[c.state().phase] in ("squeeze", "hold"):
            c.release()
        c.release_lease()


if __name__ == "__main__":
    main()
