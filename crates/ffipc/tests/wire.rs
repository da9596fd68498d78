//! The wire against its documentation and against hostile bytes: every frame's size and field
//! offsets match `docs/wire.md`; each validation error is triggered by a crafted frame; random
//! bytes never panic the validators.
//!
//! One file, over 600 lines on purpose: the layout table of `docs/wire.md` and a crafted frame
//! for each of its validation errors are checked side by side.

use ffipc::*;
use proptest::prelude::*;

/// (field, offset, size) of every field of a frame, from the compiler.
macro_rules! fields {
    ($t:ty { $($f:ident),* $(,)? }) => {{
        let v: $t = unsafe { core::mem::zeroed() };
        vec![$((stringify!($f), core::mem::offset_of!($t, $f), core::mem::size_of_val(&v.$f))),*]
    }};
}

/// (frame, size, fields) from the compiler.
type Layout = (&'static str, usize, Vec<(&'static str, usize, usize)>);
/// (frame, size, rows (field, offset, type)) from the document.
type DocTable = (String, usize, Vec<(String, usize, String)>);

fn layouts() -> Vec<Layout> {
    vec![
        (
            "AxisFeedback",
            size_of::<AxisFeedback>(),
            fields!(AxisFeedback {
                position,
                velocity,
                effort,
                status,
                reserved
            }),
        ),
        (
            "BusFeedback",
            size_of::<BusFeedback>(),
            fields!(BusFeedback {
                version,
                bus_status,
                sequence,
                stamp_ns,
                axes
            }),
        ),
        (
            "AxisCommand",
            size_of::<AxisCommand>(),
            fields!(AxisCommand {
                mode,
                reserved,
                position,
                effort
            }),
        ),
        (
            "BusCommand",
            size_of::<BusCommand>(),
            fields!(BusCommand {
                version,
                reserved,
                sequence,
                answers_sequence,
                axes
            }),
        ),
        (
            "LoopStats",
            size_of::<LoopStats>(),
            fields!(LoopStats {
                cycles,
                last_cycle_ns,
                max_cycle_ns,
                max_jitter_ns,
                deadline_misses,
                stale_frames,
                bad_frames,
                bad_requests,
                sequence_gaps,
                recorder_drops,
                replans,
                duplicate_frames,
                publish_failures,
                rt_priority
            }),
        ),
        (
            "HandState",
            size_of::<HandState>(),
            fields!(HandState {
                version,
                phase,
                reason,
                plan_id,
                in_contact_mask,
                saturated,
                sequence,
                stamp_ns,
                lease_holder,
                positions,
                efforts,
                force_mean_hand,
                force_lower_hand,
                force_upper_hand,
                force_ref_hand,
                margin,
                margin_min,
                xi,
                gravity_hand_mps2,
                phase_time_s,
                stats
            }),
        ),
        (
            "ControlRequest",
            size_of::<ControlRequest>(),
            fields!(ControlRequest {
                version,
                code,
                client_id,
                request_id,
                plan_id,
                flags,
                object_name,
                position_mm,
                rotation_wxyz,
                gravity_hand_mps2
            }),
        ),
        (
            "ControlResponse",
            size_of::<ControlResponse>(),
            fields!(ControlResponse {
                version,
                code,
                status,
                phase,
                request_id,
                lease_holder,
                plan_id,
                reason,
                d_min,
                xi,
                xi_eq,
                q_s_mm,
                object_position_mm,
                object_rotation_wxyz,
                contacts_hand_mm,
                normals_hand,
                forces_hand,
                stats,
                message,
                refusals
            }),
        ),
        (
            "Refusals",
            size_of::<Refusals>(),
            fields!(Refusals {
                by_status,
                by_controller,
                last_code,
                last_status,
                last_client_id
            }),
        ),
        (
            "SimTruth",
            size_of::<SimTruth>(),
            fields!(SimTruth {
                version,
                contact_mask,
                sequence,
                stamp_ns,
                on_seat,
                slip_mask,
                object_position_mm,
                object_rotation_wxyz,
                contact_force_hand,
                slip_mm,
                gravity_hand_mps2,
                applied_effort,
                pressure_centre_hand_mm,
                contact_moment_hand_nmm
            }),
        ),
        (
            "SimRequest",
            size_of::<SimRequest>(),
            fields!(SimRequest {
                version,
                code,
                fault_kind,
                axis,
                duration_s,
                value,
                position_mm,
                rotation_wxyz
            }),
        ),
        (
            "SimResponse",
            size_of::<SimResponse>(),
            fields!(SimResponse {
                version,
                code,
                status,
                scenario_running,
                sim_time_s,
                scenario_time_s,
                scenario_length_s,
                held,
                seated,
                message
            }),
        ),
    ]
}

/// Bytes of a type as docs/wire.md writes it: `u32`, `f64[3]`, `f64[4][3]`, `u8[64]`,
/// `AxisFeedback[18]`, `LoopStats`.
fn doc_type_size(t: &str, sizes: &std::collections::HashMap<String, usize>) -> usize {
    let (base, dims) = match t.find('[') {
        Some(i) => (&t[..i], &t[i..]),
        None => (t, ""),
    };
    let scalar = match base {
        "u8" => 1,
        "u32" => 4,
        "u64" | "f64" => 8,
        other => *sizes
            .get(other)
            .unwrap_or_else(|| panic!("docs/wire.md: unknown type {other}")),
    };
    dims.split(['[', ']'])
        .filter(|s| !s.is_empty())
        .map(|d| d.parse::<usize>().unwrap())
        .product::<usize>()
        * scalar
}

#[test]
fn frame_layouts_match_docs_wire_md() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/wire.md"))
        .unwrap();
    // Sections "### Name (N bytes)" followed by table rows "| offset | field | type | ...".
    let mut tables: Vec<DocTable> = Vec::new();
    for line in doc.lines() {
        if let Some(h) = line.strip_prefix("### ") {
            if let Some((name, rest)) = h.split_once(" (") {
                if let Some(n) = rest.strip_suffix(" bytes)") {
                    tables.push((
                        name.trim_matches('`').to_string(),
                        n.parse().unwrap(),
                        Vec::new(),
                    ));
                }
            }
        } else if line.starts_with("| ") && !line.starts_with("| offset") {
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            if let (Some(t), Ok(off)) = (tables.last_mut(), cells[1].parse::<usize>()) {
                t.2.push((
                    cells[2].trim_matches('`').to_string(),
                    off,
                    cells[3].trim_matches('`').to_string(),
                ));
            }
        }
    }
    let sizes: std::collections::HashMap<String, usize> = layouts()
        .iter()
        .map(|(n, s, _)| (n.to_string(), *s))
        .collect();
    for (name, size, fields) in layouts() {
        let (_, doc_size, rows) = tables
            .iter()
            .find(|t| t.0 == name)
            .unwrap_or_else(|| panic!("docs/wire.md has no section for {name}"));
        assert_eq!(*doc_size, size, "{name}: size");
        let doc_fields: Vec<(&str, usize, usize)> = rows
            .iter()
            .map(|(f, o, t)| (f.as_str(), *o, doc_type_size(t, &sizes)))
            .collect();
        assert_eq!(doc_fields, fields, "{name}: fields (name, offset, size)");
        // No padding: the fields tile the frame.
        let end = fields.iter().map(|(_, o, s)| o + s).max().unwrap();
        assert_eq!(end, size, "{name}: trailing padding");
        assert_eq!(
            fields.iter().map(|f| f.2).sum::<usize>(),
            size,
            "{name}: padding between fields"
        );
    }
    assert_eq!(
        tables.len(),
        layouts().len(),
        "docs/wire.md documents a frame the code lacks"
    );
}

fn feedback() -> BusFeedback {
    BusFeedback {
        version: WIRE_VERSION,
        ..BusFeedback::default()
    }
}

#[test]
fn each_feedback_and_command_error_is_reported() {
    assert_eq!(feedback().validate(), Ok(()));
    let mut f = feedback();
    f.version = 7;
    assert!(matches!(
        f.validate(),
        Err(FrameError::Version { found: 7, .. })
    ));
    let mut f = feedback();
    f.bus_status = 1 << 20;
    assert!(matches!(
        f.validate(),
        Err(FrameError::UnknownBits {
            field: "bus_status",
            ..
        })
    ));
    let mut f = feedback();
    f.axes[5].velocity = f64::NAN;
    assert_eq!(
        f.validate(),
        Err(FrameError::NonFinite {
            field: "axes.velocity",
            index: 5
        })
    );
    let mut f = feedback();
    f.axes[17].effort = 1e9;
    assert!(matches!(
        f.validate(),
        Err(FrameError::OutOfRange {
            field: "axes.effort",
            index: 17,
            ..
        })
    ));
    let mut f = feedback();
    f.axes[2].reserved = 1;
    assert_eq!(
        f.validate(),
        Err(FrameError::Reserved {
            field: "axes.reserved"
        })
    );

    let mut c = BusCommand {
        version: WIRE_VERSION,
        ..BusCommand::default()
    };
    assert_eq!(c.validate(), Ok(()));
    c.axes[4].mode = 3;
    assert_eq!(
        c.validate(),
        Err(FrameError::UnknownCode {
            field: "axes.mode",
            value: 3
        })
    );
    c.axes[4].mode = axis_mode::TORQUE;
    c.axes[4].effort = f64::INFINITY;
    assert_eq!(
        c.validate(),
        Err(FrameError::NonFinite {
            field: "axes.effort",
            index: 4
        })
    );
}

fn request(code: u32) -> ControlRequest {
    ControlRequest {
        code,
        client_id: 42,
        request_id: 1,
        ..ControlRequest::default()
    }
}

#[test]
fn a_nan_in_any_number_of_any_request_is_refused_naming_the_field() {
    for code in 1..=request_code::MAX {
        for (field, len) in [
            ("position_mm", 3),
            ("rotation_wxyz", 4),
            ("gravity_hand_mps2", 3),
        ] {
            for index in 0..len {
                let mut r = request(code);
                r.rotation_wxyz = [1.0, 0.0, 0.0, 0.0];
                let slot = match field {
                    "position_mm" => &mut r.position_mm[index],
                    "rotation_wxyz" => &mut r.rotation_wxyz[index],
                    _ => &mut r.gravity_hand_mps2[index],
                };
                *slot = f64::NAN;
                assert_eq!(
                    r.validate(),
                    Err(FrameError::NonFinite { field, index }),
                    "code {code}, {field}[{index}]"
                );
            }
        }
        // An unknown flag bit, whatever the code.
        let mut r = request(code);
        r.flags = 1 << 7;
        assert!(
            matches!(r.validate(), Err(FrameError::UnknownBits { .. })),
            "code {code}: {:?}",
            r.validate()
        );
    }
}

#[test]
fn each_request_error_is_reported() {
    assert!(matches!(
        request(request_code::PING).validate(),
        Ok(ValidRequest {
            request: ClientRequest::Ping,
            ..
        })
    ));
    assert_eq!(
        request(99).validate(),
        Err(FrameError::UnknownCode {
            field: "code",
            value: 99
        })
    );
    assert_eq!(
        request(0).validate(),
        Err(FrameError::UnknownCode {
            field: "code",
            value: 0
        })
    );
    let mut r = request(request_code::PING);
    r.client_id = 0;
    assert_eq!(r.validate(), Err(FrameError::Zero { field: "client_id" }));
    let mut r = request(request_code::PING);
    r.version = 0;
    assert!(matches!(r.validate(), Err(FrameError::Version { .. })));
    // PLAN: the name, the flags, the pose.
    let mut r = request(request_code::PLAN);
    assert!(
        matches!(
            r.validate(),
            Err(FrameError::BadName {
                field: "object_name",
                ..
            })
        ),
        "empty name"
    );
    r.object_name = fixed_str("door mirror").unwrap();
    assert!(
        matches!(r.validate(), Err(FrameError::BadName { .. })),
        "space in the name"
    );
    r.object_name = fixed_str("door_mirror").unwrap();
    r.object_name[40] = b'x';
    assert!(
        matches!(r.validate(), Err(FrameError::BadName { .. })),
        "bytes after the NUL padding"
    );
    r.object_name = fixed_str("door_mirror").unwrap();
    assert!(matches!(
        r.validate(),
        Ok(ValidRequest {
            request: ClientRequest::Plan {
                pose: None,
                full_pose: false,
                ..
            },
            ..
        })
    ));
    r.flags = 1 << 5;
    assert!(matches!(
        r.validate(),
        Err(FrameError::UnknownBits { field: "flags", .. })
    ));
    r.flags = plan_flags::USE_POSE;
    r.position_mm[1] = f64::NAN;
    assert_eq!(
        r.validate(),
        Err(FrameError::NonFinite {
            field: "position_mm",
            index: 1
        })
    );
    r.position_mm = [0.0, 1e5, 0.0];
    assert!(matches!(
        r.validate(),
        Err(FrameError::OutOfRange {
            field: "position_mm",
            ..
        })
    ));
    r.position_mm = [10.0, 340.0, 63.0];
    r.rotation_wxyz = [1.0, 0.1, 0.0, 0.0];
    assert!(matches!(r.validate(), Err(FrameError::NotUnit { .. })));
    r.rotation_wxyz = [1.0, 0.0, 0.0, 0.0];
    let v = r.validate().unwrap();
    assert!(matches!(
        v.request,
        ClientRequest::Plan { pose: Some(_), .. }
    ));
    assert_eq!(
        v.request.to_frame(42, 1),
        r,
        "validation and encoding are inverse"
    );
    // GRASP needs a plan id; SET_ORIENTATION a sane vector.
    assert_eq!(
        request(request_code::GRASP).validate(),
        Err(FrameError::Zero { field: "plan_id" })
    );
    let mut r = request(request_code::SET_ORIENTATION);
    r.gravity_hand_mps2 = [0.0, f64::NEG_INFINITY, 0.0];
    assert!(matches!(r.validate(), Err(FrameError::NonFinite { .. })));
    r.gravity_hand_mps2 = [0.0, 500.0, 0.0];
    assert_eq!(
        r.validate(),
        Err(FrameError::NormTooLarge {
            field: "gravity_hand_mps2",
            norm: 500.0,
            limit: 100.0
        })
    );
    // The norm, not each component: (80, 80, 0) is 113 m/s².
    r.gravity_hand_mps2 = [80.0, 80.0, 0.0];
    assert!(matches!(r.validate(), Err(FrameError::NormTooLarge { .. })));
    // Every code round-trips through its typed form.
    for code in 1..=request_code::MAX {
        let mut r = request(code);
        r.plan_id = 3;
        r.object_name = fixed_str("bracket").unwrap();
        r.gravity_hand_mps2 = [0.0, 9.81, 0.0];
        let v = r.validate().unwrap_or_else(|e| panic!("code {code}: {e}"));
        assert_eq!(v.request.code(), code);
    }
    // Lengths.
    assert!(matches!(
        ControlRequest::from_bytes(&[0u8; 10]),
        Err(FrameError::Length {
            expected: 176,
            found: 10,
            ..
        })
    ));
}

#[test]
fn responses_states_and_truth_are_checked_too() {
    let mut r = ControlResponse::answering(&request(request_code::PING));
    assert_eq!(r.validate(), Ok(()));
    r.status = 77;
    assert!(matches!(
        r.validate(),
        Err(FrameError::UnknownCode {
            field: "status",
            ..
        })
    ));
    let r = ControlResponse::answering(&request(request_code::PLAN))
        .with_error(response_status::UNKNOWN_OBJECT, "no such object: ß");
    assert_eq!(r.validate(), Ok(()));
    assert_eq!(r.message(), "no such object: ß");
    // The refusals: counted by a refusal status only, the last one named consistently.
    let mut r = ControlResponse::answering(&request(request_code::PING));
    r.refusals
        .count(request_code::PLAN, response_status::UNKNOWN_OBJECT, 7);
    r.refusals.by_controller = 2;
    assert_eq!(r.validate(), Ok(()));
    assert_eq!(r.refusals.total(), 3);
    for (edit, field) in [
        (
            (|f: &mut Refusals| f.by_status[response_status::PLAN_FAILED as usize] = 1)
                as fn(&mut Refusals),
            "refusals.by_status",
        ),
        (
            |f| f.last_status = response_status::INTERNAL,
            "refusals.last_status",
        ),
        (|f| f.last_status = 99, "refusals.last_status"),
    ] {
        let mut bad = r;
        edit(&mut bad.refusals);
        assert!(
            matches!(bad.validate(), Err(FrameError::UnknownCode { field: f, .. }) if f == field),
            "{field}: {:?}",
            bad.validate()
        );
    }
    assert!(
        (0..=response_status::MAX)
            .filter(|&s| Refusals::is_refusal(s))
            .eq([1, 2, 3, 4, 6, 7]),
        "the refusal statuses of docs/wire.md"
    );
    let mut s = HandState {
        version: WIRE_VERSION,
        margin: [f64::INFINITY; 4],
        margin_min: f64::INFINITY,
        ..HandState::default()
    };
    assert_eq!(s.validate(), Ok(()), "+∞ margins mean no grasp");
    s.margin[2] = f64::NAN;
    assert!(matches!(
        s.validate(),
        Err(FrameError::NonFinite {
            field: "margin",
            index: 2
        })
    ));
    s.margin[2] = 1.0;
    s.phase = 9;
    assert!(matches!(
        s.validate(),
        Err(FrameError::UnknownCode { field: "phase", .. })
    ));
    let mut t = SimTruth {
        version: WIRE_VERSION,
        object_rotation_wxyz: [1.0, 0.0, 0.0, 0.0],
        ..SimTruth::default()
    };
    assert_eq!(t.validate(), Ok(()));
    t.slip_mask = 0x10;
    assert!(matches!(t.validate(), Err(FrameError::UnknownBits { .. })));
    let mut q = SimRequest {
        version: WIRE_VERSION,
        code: sim_request_code::INJECT_FAULT,
        fault_kind: fault_kind::DEAD_MOTOR,
        axis: 18,
        ..SimRequest::default()
    };
    assert!(matches!(
        q.validate(),
        Err(FrameError::UnknownCode { field: "axis", .. })
    ));
    q.axis = 3;
    q.duration_s = -1.0;
    assert!(matches!(
        q.validate(),
        Err(FrameError::OutOfRange {
            field: "duration_s",
            ..
        })
    ));
    // SEAT: a finite position and a unit quaternion; RUN_UNTIL: a bus time ≥ 0.
    let mut seat = SimRequest {
        version: WIRE_VERSION,
        code: sim_request_code::SEAT,
        position_mm: [-30.0, 320.0, 5.0],
        rotation_wxyz: [1.0, 0.0, 0.0, 0.0],
        ..SimRequest::default()
    };
    assert_eq!(seat.validate(), Ok(()));
    seat.rotation_wxyz = [0.0; 4];
    assert!(matches!(
        seat.validate(),
        Err(FrameError::NotUnit {
            field: "rotation_wxyz",
            ..
        })
    ));
    seat.rotation_wxyz = [1.0, 0.0, 0.0, 0.0];
    seat.position_mm[1] = f64::NAN;
    assert!(matches!(
        seat.validate(),
        Err(FrameError::NonFinite {
            field: "position_mm",
            index: 1
        })
    ));
    let mut until = SimRequest {
        version: WIRE_VERSION,
        code: sim_request_code::RUN_UNTIL,
        value: 2.5,
        ..SimRequest::default()
    };
    assert_eq!(until.validate(), Ok(()));
    until.value = -0.001;
    assert!(matches!(
        until.validate(),
        Err(FrameError::OutOfRange { field: "value", .. })
    ));
}

#[test]
fn axis_numbering_covers_every_joint_once() {
    let mut seen = [false; AXES];
    for f in 0..FINGERS {
        for j in 1..=5 {
            match axis_index(f, j) {
                Some(a) => {
                    assert!(!seen[a]);
                    seen[a] = true;
                    assert_eq!(axis_joint(a), Some((f, j)));
                }
                None => assert!(f >= 2 && j == 1, "finger {f} q{j}"),
            }
        }
    }
    assert!(seen.iter().all(|s| *s));
    assert_eq!(axis_joint(AXES), None);
}

#[test]
fn service_prefixes_are_checked() {
    assert!(ServiceNames::new("ffhand").is_ok());
    assert_eq!(
        ServiceNames::new("test/run-1_a").unwrap().bus_feedback(),
        "test/run-1_a/bus/feedback"
    );
    for bad in ["", "a//b", "/a", "a/", "a b", &"x".repeat(65)] {
        assert!(
            matches!(ServiceNames::new(bad), Err(IpcError::BadPrefix { .. })),
            "{bad:?}"
        );
    }
}

fn check_random<T: Frame>(bytes: &[u8], validate: impl Fn(&T) -> bool) {
    match T::from_bytes(bytes) {
        Ok(frame) => {
            let _ = validate(&frame);
            assert_eq!(frame.as_bytes(), bytes);
        }
        Err(FrameError::Length {
            expected, found, ..
        }) => {
            assert_eq!(expected, size_of::<T>());
            assert_eq!(found, bytes.len());
        }
        Err(e) => panic!("from_bytes only fails on length: {e}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Any bytes of any length: the validators answer, never panic.
    #[test]
    fn random_bytes_never_panic_the_validators(len in prop_oneof![Just(0usize), 0usize..700, Just(176), Just(640), Just(600), Just(456), Just(888), Just(240)],
                                              seed in any::<u64>(), fill in any::<u8>(), version_ok in any::<bool>()) {
        let mut state = seed;
        let mut bytes: Vec<u8> = (0..len).map(|_| {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            if fill % 3 == 0 { fill } else { (state >> 33) as u8 }
        }).collect();
        if version_ok && len >= 4 {
            bytes[..4].copy_from_slice(&WIRE_VERSION.to_ne_bytes());
        }
        check_random::<BusFeedback>(&bytes, |f| f.validate().is_ok());
        check_random::<BusCommand>(&bytes, |f| f.validate().is_ok());
        check_random::<HandState>(&bytes, |f| f.validate().is_ok());
        check_random::<ControlRequest>(&bytes, |f| f.validate().is_ok());
        check_random::<ControlResponse>(&bytes, |f| f.validate().is_ok());
        check_random::<SimTruth>(&bytes, |f| f.validate().is_ok());
        check_random::<SimRequest>(&bytes, |f| f.validate().is_ok());
        check_random::<SimResponse>(&bytes, |f| f.validate().is_ok());
    }

    /// A valid request with one field overwritten by random bits: still no panic, and an
    /// error names a field.
    #[test]
    fn corrupted_requests_are_refused_cleanly(code in 1u32..=request_code::MAX, offset in 0usize..176, byte in any::<u8>()) {
        let mut r = request(code);
        r.plan_id = 1;
        r.object_name = fixed_str("door_mirror").unwrap();
        r.gravity_hand_mps2 = [0.0, 9.81, 0.0];
        let mut bytes = r.as_bytes().to_vec();
        bytes[offset] = byte;
        let r = ControlRequest::from_bytes(&bytes).unwrap();
        if let Err(e) = r.validate() {
            prop_assert!(!e.to_string().is_empty());
        }
    }
}

/// The Python client's `PHASES` and `REASONS` lists are the wire's code tables.
#[test]
fn the_python_client_names_the_codes_as_the_wire_does() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../clients/python/ffhand_client.py"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let list = |name: &str| -> Vec<String> {
        let start = text.find(&format!("{name} = [")).unwrap() + name.len() + 4;
        let end = start + text[start..].find(']').unwrap();
        text[start..end]
            .split(',')
            .map(|s| s.trim().trim_matches('"').to_string())
            .filter(|s| !s.is_empty())
            .collect()
    };
    assert_eq!(list("PHASES"), ffipc::phase::NAMES.to_vec());
    assert_eq!(list("REASONS"), ffipc::reason::NAMES.to_vec());
}
