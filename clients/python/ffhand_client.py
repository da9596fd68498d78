"""A Python client of the ffhand daemon over iceoryx2 (PyPI ``iceoryx2`` 0.10).

The frames are ctypes structures that follow ``docs/wire.md`` field by field (the test
``test_client.py`` checks their sizes against the document); iceoryx2 matches them to the
daemon's by type name (``ffhand::<Frame>``), size and alignment.

    from ffhand_client import Client
    with Client("ffhand") as c:
        print(c.ping().phase)
        c.acquire_lease()
        plan = c.plan("door_mirror")
        c.grasp(plan.plan_id)
        print(c.state().margin_min)
        c.release()
"""

import ctypes
import time

import iceoryx2 as iox2

WIRE_VERSION = 3
AXES = 18
FINGERS = 4
NAME_LEN = 64
MESSAGE_LEN = 128

# HandState.phase and HandState.reason codes, in code order (the same table as ffipc's codes;
# a Rust test compares these two lists with it).
PHASES = ["idle", "preshape", "approach", "squeeze", "hold", "release", "fault"]
REASONS = ["none", "aborted", "stale feedback", "bad time stamp", "non-finite input",
           "drive fault", "joint limit", "q3+q4 limit", "actuator saturation",
           "force outside its polyhedron", "preshape timeout", "approach timeout",
           "contact missing", "squeeze timeout", "release timeout", "unreachable",
           "request refused", "tracking error"]

# Request codes (docs/wire.md, ControlRequest.code).
PING, PLAN, GRASP, RELEASE, ABORT, SET_ORIENTATION = 1, 2, 3, 4, 5, 6
ACQUIRE_LEASE, RELEASE_LEASE, GET_STATISTICS, RESET_FAULT = 7, 8, 9, 10
STATUS_NAMES = ["ok", "bad request", "lease held", "unknown object", "unknown plan",
                "plan failed", "refused", "busy", "internal"]
USE_POSE, FULL_POSE = 1, 2

f64 = ctypes.c_double
u32 = ctypes.c_uint32
u64 = ctypes.c_uint64
Vec3 = f64 * 3
Forces = Vec3 * FINGERS


class _Frame(ctypes.Structure):
    """A wire frame: its iceoryx2 type name is ``ffhand::<class name>``."""

    @classmethod
    def type_name(cls):
        return "ffhand::" + cls.__name__


class LoopStats(_Frame):
    _fields_ = [("cycles", u64), ("last_cycle_ns", u64), ("max_cycle_ns", u64),
                ("max_jitter_ns", u64), ("deadline_misses", u64), ("stale_frames", u64),
                ("bad_frames", u64), ("bad_requests", u64), ("sequence_gaps", u64),
                ("recorder_drops", u64), ("replans", u64),
                ("duplicate_frames", u64), ("publish_failures", u64), ("rt_priority", u64)]


class HandState(_Frame):
    _fields_ = [("version", u32), ("phase", u32), ("reason", u32), ("plan_id", u32),
                ("in_contact_mask", u32), ("saturated", u32), ("sequence", u64),
                ("stamp_ns", u64), ("lease_holder", u64), ("positions", f64 * AXES),
                ("efforts", f64 * AXES), ("force_mean_hand", Forces),
                ("force_lower_hand", Forces), ("force_upper_hand", Forces),
                ("force_ref_hand", Forces), ("margin", f64 * FINGERS), ("margin_min", f64),
                ("xi", f64), ("gravity_hand_mps2", Vec3), ("phase_time_s", f64),
                ("stats", LoopStats)]


class ControlRequest(_Frame):
    _fields_ = [("version", u32), ("code", u32), ("client_id", u64), ("request_id", u64),
                ("plan_id", u32), ("flags", u32), ("object_name", ctypes.c_uint8 * NAME_LEN),
                ("position_mm", Vec3), ("rotation_wxyz", f64 * 4), ("gravity_hand_mps2", Vec3)]


class Refusals(_Frame):
    # by_status[k]: refusals answered with status k (1 BAD_REQUEST, 2 LEASE_HELD,
    # 3 UNKNOWN_OBJECT, 4 UNKNOWN_PLAN, 6 REFUSED, 7 BUSY); docs/wire.md.
    _fields_ = [("by_status", u64 * 9), ("by_controller", u64), ("last_code", u32),
                ("last_status", u32), ("last_client_id", u64)]


class ControlResponse(_Frame):
    _fields_ = [("version", u32), ("code", u32), ("status", u32), ("phase", u32),
                ("request_id", u64), ("lease_holder", u64), ("plan_id", u32), ("reason", u32),
                ("d_min", f64), ("xi", f64), ("xi_eq", f64), ("q_s_mm", f64 * 2),
                ("object_position_mm", Vec3), ("object_rotation_wxyz", f64 * 4),
                ("contacts_hand_mm", Forces), ("normals_hand", Forces), ("forces_hand", Forces),
                ("stats", LoopStats), ("message", ctypes.c_uint8 * MESSAGE_LEN),
                ("refusals", Refusals)]

    def text(self):
        raw = bytes(self.message)
        return raw.split(b"\0", 1)[0].decode("utf-8", "replace")


class Rejected(Exception):
    """The daemon answered with an error status."""

    def __init__(self, request, response):
        self.status = response.status
        self.message = response.text()
        name = STATUS_NAMES[self.status] if self.status < len(STATUS_NAMES) else "status %d" % self.status
        super().__init__("%s: %s — %s" % (request, name, self.message))


class Timeout(Exception):
    """No answer in time."""


def _check_state(s):
    """The checks of HandState::validate that a reader needs (docs/wire.md, Validation)."""
    if s.version != WIRE_VERSION:
        raise ValueError("HandState: wire version %d" % s.version)
    if s.phase >= len(PHASES):
        raise ValueError("HandState: unknown phase %d" % s.phase)
    return s


class Client:
    """A connection to ``ffd serve`` under ``prefix``."""

    def __init__(self, prefix="ffhand", client_id=None, timeout_s=2.0, plan_timeout_s=60.0):
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        self.prefix = prefix
        self.client_id = client_id or ((int(time.time_ns()) ^ (id(self) << 20)) & 0xFFFFFFFFFFFF) | 1
        self.timeout_s = timeout_s
        self.plan_timeout_s = plan_timeout_s
        self._next = 1
        self.node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
        name = iox2.ServiceName.new(prefix + "/control")
        # The daemon creates the services, sized by its [ipc] configuration; a client
        # opens them asking nothing but their payload types (docs/wire.md, Services).
        self._control = (self.node.service_builder(name)
                         .request_response(ControlRequest, ControlResponse)
                         .open())
        self._client = self._control.client_builder().create()
        self._event = self.node.service_builder(name).event().open()
        self._notifier = self._event.notifier_builder().create()
        state = iox2.ServiceName.new(prefix + "/state")
        self._state_service = (self.node.service_builder(state)
                               .publish_subscribe(HandState)
                               .open())
        self._subscriber = self._state_service.subscriber_builder().create()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        for attr in ("_subscriber", "_notifier", "_client"):
            if hasattr(self, attr):
                delattr(self, attr)

    def request(self, code, timeout_s=None, **fields):
        """Sends one request frame and returns the response (raises Rejected on an error)."""
        req = ControlRequest(version=WIRE_VERSION, code=code, client_id=self.client_id,
                             request_id=self._next)
        req.rotation_wxyz[0] = 1.0
        self._next += 1
        for k, v in fields.items():
            if k == "object_name":
                raw = v.encode("ascii")
                ctypes.memmove(req.object_name, raw, len(raw))
            elif isinstance(v, (list, tuple)):
                arr = getattr(req, k)
                for i, x in enumerate(v):
                    arr[i] = x
            else:
                setattr(req, k, v)
        pending = self._client.send_copy(req)
        self._notifier.notify()
        deadline = time.monotonic() + (timeout_s or self.timeout_s)
        while time.monotonic() < deadline:
            response = pending.receive()
            if response is not None:
                r = ControlResponse.from_buffer_copy(response.payload().contents)
                if r.version != WIRE_VERSION:
                    raise ValueError("ControlResponse: wire version %d" % r.version)
                if r.status != 0:
                    raise Rejected(code, r)
                return r
            time.sleep(0.0002)
        raise Timeout("request %d: no response within %.1f s" % (code, timeout_s or self.timeout_s))

    def ping(self):
        return self.request(PING)

    def plan(self, object_name, position_mm=None, rotation_wxyz=None, full_pose=False):
        fields = {"object_name": object_name}
        flags = FULL_POSE if full_pose else 0
        if position_mm is not None:
            flags |= USE_POSE
            fields["position_mm"] = position_mm
            fields["rotation_wxyz"] = rotation_wxyz or (1.0, 0.0, 0.0, 0.0)
        return self.request(PLAN, timeout_s=self.plan_timeout_s, flags=flags, **fields)

    def grasp(self, plan_id):
        return self.request(GRASP, plan_id=plan_id)

    def release(self):
        return self.request(RELEASE)

    def abort(self):
        return self.request(ABORT)

    def reset_fault(self):
        return self.request(RESET_FAULT)

    def set_orientation(self, gravity_hand_mps2):
        return self.request(SET_ORIENTATION, gravity_hand_mps2=gravity_hand_mps2)

    def acquire_lease(self):
        return self.request(ACQUIRE_LEASE)

    def release_lease(self):
        return self.request(RELEASE_LEASE)

    def statistics(self):
        return self.request(GET_STATISTICS).stats

    def state(self, timeout_s=1.0):
        """The newest hand state (waits up to ``timeout_s`` for one)."""
        deadline = time.monotonic() + timeout_s
        latest = None
        while True:
            sample = self._subscriber.receive()
            while sample is not None:
                latest = HandState.from_buffer_copy(sample.payload().contents)
                sample = self._subscriber.receive()
            if latest is not None:
                return _check_state(latest)
            if time.monotonic() > deadline:
                raise Timeout("no hand state within %.1f s" % timeout_s)
            time.sleep(0.001)
