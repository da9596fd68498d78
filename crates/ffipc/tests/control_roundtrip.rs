//! A client and a server in two processes exchange every request type over iceoryx2, and the
//! client reads the server's state. The server is this test binary re-run with
//! `FFIPC_TEST_SERVER=<prefix>` (its `server_process` test is ignored otherwise); each run uses
//! its own prefix, and the child is stopped on every exit path.

use std::process::{Child, Command};
use std::time::{Duration, Instant};

use ffipc::*;

const SERVER_ENV: &str = "FFIPC_TEST_SERVER";

struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The server side: answers each request from its fields, so the client can check that
/// every field crossed intact. Exits on RESET_FAULT (the last request of the test), or after
/// 30 s without a request.
fn serve(prefix: &str) {
    let names = ServiceNames::new(prefix).unwrap();
    let (node, _) = node("ffipc-test-server", Signals::Leave).unwrap();
    let server = ControlServer::new(&node, &names).unwrap();
    let state = StatePublisher::new(&node, &names).unwrap();
    let mut lease = 0u64;
    let mut bad = 0u64;
    let mut last = Instant::now();
    let mut cycle = 0u64;
    while last.elapsed() < Duration::from_secs(30) {
        cycle += 1;
        state
            .publish(&HandState {
                version: WIRE_VERSION,
                sequence: cycle,
                lease_holder: lease,
                margin: [f64::INFINITY; 4],
                margin_min: f64::INFINITY,
                stats: LoopStats {
                    bad_requests: bad,
                    ..LoopStats::default()
                },
                ..HandState::default()
            })
            .unwrap();
        let Some(incoming) = server.wait(Duration::from_millis(2)).unwrap() else {
            continue;
        };
        last = Instant::now();
        let mut r = ControlResponse::answering(&incoming.frame);
        let stop = match incoming.request {
            Err(e) => {
                bad += 1;
                r = r.with_error(response_status::BAD_REQUEST, &e.to_string());
                false
            }
            Ok(v) => {
                let holder_ok = lease == v.client_id;
                match v.request {
                    ClientRequest::Plan {
                        object,
                        pose,
                        full_pose,
                    } => {
                        if object.as_str() == "no_such_part" {
                            r = r.with_error(
                                response_status::UNKNOWN_OBJECT,
                                "no_such_part: not in the library",
                            );
                        } else {
                            r.plan_id = 7;
                            r.d_min = object.as_str().len() as f64;
                            r.xi = f64::from(u8::from(full_pose));
                            if let Some(p) = pose {
                                r.object_position_mm = p.position_mm;
                                r.object_rotation_wxyz = p.rotation_wxyz;
                            }
                        }
                    }
                    ClientRequest::AcquireLease => {
                        if lease == 0 || holder_ok {
                            lease = v.client_id;
                        } else {
                            r = r.with_error(response_status::LEASE_HELD, "held by another client");
                        }
                    }
                    ClientRequest::ReleaseLease if holder_ok => lease = 0,
                    req if req.needs_lease() && !holder_ok => {
                        r = r.with_error(response_status::LEASE_HELD, "held by another client");
                    }
                    ClientRequest::Grasp { plan_id } => r.plan_id = plan_id,
                    ClientRequest::SetOrientation { gravity_hand_mps2 } => {
                        r.forces_hand[0] = gravity_hand_mps2
                    }
                    ClientRequest::GetStatistics => r.stats.cycles = cycle,
                    ClientRequest::Abort => r.phase = 6,
                    _ => {}
                }
                v.request == ClientRequest::ResetFault
            }
        };
        r.lease_holder = lease;
        incoming.respond(&r).unwrap();
        if stop {
            // Let the client read the answer before the service goes.
            std::thread::sleep(Duration::from_millis(100));
            return;
        }
    }
}

#[test]
#[ignore = "the server half of every_request_type_crosses_between_two_processes"]
fn server_process() {
    if let Ok(prefix) = std::env::var(SERVER_ENV) {
        serve(&prefix);
    }
}

fn connect(prefix: &str, id: u64) -> Client {
    let start = Instant::now();
    loop {
        match Client::builder()
            .prefix(prefix)
            .client_id(id)
            .timeout(Duration::from_secs(5))
            .connect()
        {
            Ok(c) => return c,
            Err(ClientError::Ipc(IpcError::NotRunning { .. }))
                if start.elapsed() < Duration::from_secs(20) =>
            {
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => panic!("connect: {e}"),
        }
    }
}

#[test]
fn every_request_type_crosses_between_two_processes() {
    let prefix = format!("ffipc_rt_{}", std::process::id());
    // Before the server runs, a client gets a clear error.
    match Client::builder().prefix(&prefix).connect() {
        Err(ClientError::Ipc(IpcError::NotRunning { service, .. })) => {
            assert!(service.ends_with("/control"))
        }
        Err(e) => panic!("expected NotRunning, got {e}"),
        Ok(_) => panic!("connected to nothing"),
    }
    let child = Command::new(std::env::current_exe().unwrap())
        .args(["server_process", "--exact", "--ignored", "--nocapture"])
        .env(SERVER_ENV, &prefix)
        .spawn()
        .unwrap();
    let _guard = KillOnDrop(child);
    let a = connect(&prefix, 11);
    let b = connect(&prefix, 22);

    assert_eq!(a.ping().unwrap().code, request_code::PING);
    let plan = a.plan(&PlanRequest::named("door_mirror").unwrap()).unwrap();
    assert_eq!((plan.plan_id, plan.d_min, plan.xi), (7, 11.0, 0.0));
    let pose = ObjectPoseHand {
        position_mm: [10.0, 340.0, 63.0],
        rotation_wxyz: [0.0, 1.0, 0.0, 0.0],
    };
    let plan = b
        .plan(&PlanRequest {
            object: ObjectName::new("bracket").unwrap(),
            pose: Some(pose),
            full_pose: true,
        })
        .unwrap();
    assert_eq!(
        (plan.xi, plan.object_position_mm, plan.object_rotation_wxyz),
        (1.0, pose.position_mm, pose.rotation_wxyz)
    );
    match a.plan(&PlanRequest::named("no_such_part").unwrap()) {
        Err(ClientError::Rejected {
            status, message, ..
        }) => {
            assert_eq!(status, response_status::UNKNOWN_OBJECT);
            assert!(message.contains("no_such_part"));
        }
        other => panic!("{other:?}"),
    }
    // The lease: a holds it, b cannot command motion, anyone may abort.
    assert_eq!(a.acquire_lease().unwrap().lease_holder, 11);
    assert!(matches!(
        b.acquire_lease(),
        Err(ClientError::Rejected {
            status: response_status::LEASE_HELD,
            ..
        })
    ));
    assert!(matches!(
        b.grasp(7),
        Err(ClientError::Rejected {
            status: response_status::LEASE_HELD,
            ..
        })
    ));
    assert_eq!(a.grasp(7).unwrap().plan_id, 7);
    assert_eq!(
        a.set_orientation([0.0, 6.9, 6.9]).unwrap().forces_hand[0],
        [0.0, 6.9, 6.9]
    );
    assert_eq!(a.release().unwrap().code, request_code::RELEASE);
    assert_eq!(b.abort().unwrap().phase, 6);
    assert!(a.statistics().unwrap().cycles > 0);
    // A malformed frame gets a typed error back, and is counted.
    let mut bad = ClientRequest::Ping.to_frame(11, 99);
    bad.code = 99;
    let r = a.send_frame(&bad, Duration::from_secs(5)).unwrap();
    assert_eq!(
        (r.status, r.code, r.request_id),
        (response_status::BAD_REQUEST, 99, 99)
    );
    assert!(r.message().contains("unknown code 99"), "{}", r.message());
    let mut nan = ClientRequest::SetOrientation {
        gravity_hand_mps2: [0.0; 3],
    }
    .to_frame(11, 100);
    nan.gravity_hand_mps2[1] = f64::NAN;
    let r = a.send_frame(&nan, Duration::from_secs(5)).unwrap();
    assert!(r.message().contains("gravity_hand_mps2"), "{}", r.message());
    // The state stream: the latest sample, then a newer one.
    let s1 = a.wait_state(Duration::from_secs(5)).unwrap();
    let s2 = a.wait_state(Duration::from_secs(5)).unwrap();
    assert!(s2.sequence > s1.sequence);
    assert_eq!(s2.lease_holder, 11);
    let deadline = Instant::now() + Duration::from_secs(5);
    while a
        .wait_state(Duration::from_secs(5))
        .unwrap()
        .stats
        .bad_requests
        < 2
    {
        assert!(
            Instant::now() < deadline,
            "the server did not count the bad requests"
        );
    }
    assert_eq!(a.release_lease().unwrap().lease_holder, 0);
    assert_eq!(b.acquire_lease().unwrap().lease_holder, 22);
    assert_eq!(b.reset_fault().unwrap().code, request_code::RESET_FAULT);
}

#[test]
fn an_opener_with_incompatible_settings_gets_a_clear_error() {
    let prefix = format!("ffipc_incompat_{}", std::process::id());
    let names = ServiceNames::new(&prefix).unwrap();
    let (node, _) = ffipc::node("ffipc-test-incompat", Signals::Leave).unwrap();
    // Someone else made <prefix>/state with room for two subscribers only, and
    // <prefix>/bus/feedback with another payload type.
    let _state = node
        .service_builder(&names.state().as_str().try_into().unwrap())
        .publish_subscribe::<HandState>()
        .max_subscribers(2)
        .create()
        .unwrap();
    let _bus = node
        .service_builder(&names.bus_feedback().as_str().try_into().unwrap())
        .publish_subscribe::<u64>()
        .create()
        .unwrap();
    match StatePublisher::new(&node, &names) {
        Err(IpcError::Incompatible { service, detail }) => {
            assert!(service.ends_with("/state"));
            assert!(detail.contains("Subscribers"), "{detail}");
        }
        Err(e) => panic!("expected Incompatible, got {e}"),
        Ok(_) => panic!("opened a service that cannot hold 16 subscribers"),
    }
    match BusMaster::new(&node, &names) {
        Err(e @ IpcError::Incompatible { .. }) => {
            let text = e.to_string();
            assert!(
                text.contains("/bus/feedback") && text.contains("IncompatibleTypes"),
                "{text}"
            );
        }
        Err(e) => panic!("expected Incompatible, got {e}"),
        Ok(_) => panic!("opened a service of another payload type"),
    }
}
