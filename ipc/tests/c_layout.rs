//! `include/mmae_ipc.h` against the Rust definitions: compiles a C program that prints the
//! size, alignment and every field offset of each struct and the value of every constant, and
//! compares the output with `size_of`, `align_of`, `offset_of!` and the Rust constants.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::mem::{align_of, offset_of, size_of};
use std::path::{Path, PathBuf};
use std::process::Command;

use mmae_ipc::{
    ControlMode, GroundTruth, LaserScan, LifecycleState, NodeStatus, Odometry, Qos, VelocityCommand, cmd_flags, events,
    odom_flags, scan_flags, services, status_flags, truth_flags,
};

/// Size of a field's type, from an accessor, without needing a value.
fn field_size<S, F>(_: fn(&S) -> &F) -> usize {
    size_of::<F>()
}

struct StructLayout {
    c_type: &'static str,
    size: usize,
    align: usize,
    /// (name, offset, size), in declaration order.
    fields: Vec<(&'static str, usize, usize)>,
}

macro_rules! layout {
    ($c_type:literal, $ty:ty, [$($field:ident),+ $(,)?]) => {
        StructLayout {
            c_type: $c_type,
            size: size_of::<$ty>(),
            align: align_of::<$ty>(),
            fields: vec![$((stringify!($field), offset_of!($ty, $field), field_size(|s: &$ty| &s.$field))),+],
        }
    };
}

fn layouts() -> Vec<StructLayout> {
    vec![
        layout!(
            "mmae_laser_scan_t",
            LaserScan,
            [stamp_ns, seq, angle_min_rad, angle_increment_rad, range_max_m, ranges_m, flags, invalid_beams, _pad,]
        ),
        layout!(
            "mmae_velocity_command_t",
            VelocityCommand,
            [stamp_ns, seq, input_stamp_ns, linear_mps, angular_rps, confidence, flags, mode, _pad,]
        ),
        layout!(
            "mmae_odometry_t",
            Odometry,
            [
                stamp_ns,
                seq,
                x_m,
                y_m,
                theta_rad,
                linear_mps,
                angular_rps,
                left_wheel_mps,
                right_wheel_mps,
                battery_v,
                flags,
                bumpers,
                _pad,
            ]
        ),
        layout!(
            "mmae_node_status_t",
            NodeStatus,
            [
                stamp_ns,
                seq,
                started_ns,
                cycles,
                missed_deadlines,
                faults,
                reconnects,
                dropped_bytes,
                messages_in,
                messages_out,
                pid,
                flags,
                state,
                _pad,
                node,
                last_error,
            ]
        ),
        layout!(
            "mmae_ground_truth_t",
            GroundTruth,
            [stamp_ns, seq, x_m, y_m, theta_rad, distance_m, collisions, linear_mps, angular_rps, flags, _pad, world,]
        ),
    ]
}

fn string_constants() -> Vec<(&'static str, &'static str)> {
    vec![
        ("MMAE_SERVICE_SCAN", services::SCAN),
        ("MMAE_SERVICE_SCAN_EVENT", services::SCAN_EVENT),
        ("MMAE_SERVICE_CMD_VEL", services::CMD_VEL),
        ("MMAE_SERVICE_CMD_VEL_EVENT", services::CMD_VEL_EVENT),
        ("MMAE_SERVICE_CMD_VEL_EXECUTED", services::CMD_VEL_EXECUTED),
        ("MMAE_SERVICE_CMD_VEL_EXECUTED_EVENT", services::CMD_VEL_EXECUTED_EVENT),
        ("MMAE_SERVICE_ODOM", services::ODOM),
        ("MMAE_SERVICE_ODOM_EVENT", services::ODOM_EVENT),
        ("MMAE_SERVICE_STATUS", services::STATUS),
        ("MMAE_SERVICE_STATUS_EVENT", services::STATUS_EVENT),
        ("MMAE_SERVICE_GROUND_TRUTH", services::GROUND_TRUTH),
        ("MMAE_SERVICE_GROUND_TRUTH_EVENT", services::GROUND_TRUTH_EVENT),
        ("MMAE_SERVICE_EVENT_SUFFIX", services::EVENT_SUFFIX),
        ("MMAE_TYPE_NAME_LASER_SCAN", <LaserScan as mmae_ipc::Message>::TYPE_NAME),
        ("MMAE_TYPE_NAME_VELOCITY_COMMAND", <VelocityCommand as mmae_ipc::Message>::TYPE_NAME),
        ("MMAE_TYPE_NAME_ODOMETRY", <Odometry as mmae_ipc::Message>::TYPE_NAME),
        ("MMAE_TYPE_NAME_NODE_STATUS", <NodeStatus as mmae_ipc::Message>::TYPE_NAME),
        ("MMAE_TYPE_NAME_GROUND_TRUTH", <GroundTruth as mmae_ipc::Message>::TYPE_NAME),
        ("MMAE_USER_HEADER_TYPE_NAME", std::any::type_name::<()>()),
    ]
}

fn integer_constants() -> Vec<(String, u64)> {
    let mut v: Vec<(String, u64)> = vec![
        ("MMAE_USER_HEADER_SIZE".into(), size_of::<()>() as u64),
        ("MMAE_USER_HEADER_ALIGNMENT".into(), align_of::<()>() as u64),
        ("MMAE_LASER_SCAN_BEAMS".into(), LaserScan::BEAMS as u64),
        ("MMAE_NODE_STATUS_NODE_LEN".into(), NodeStatus::NODE_LEN as u64),
        ("MMAE_NODE_STATUS_LAST_ERROR_LEN".into(), NodeStatus::LAST_ERROR_LEN as u64),
        ("MMAE_GROUND_TRUTH_WORLD_LEN".into(), GroundTruth::WORLD_LEN as u64),
        ("MMAE_EVENT_ID_SAMPLE".into(), events::SAMPLE.as_value() as u64),
        ("MMAE_EVENT_ID_PUBLISHER_CREATED".into(), events::PUBLISHER_CREATED.as_value() as u64),
        ("MMAE_EVENT_ID_PUBLISHER_DROPPED".into(), events::PUBLISHER_DROPPED.as_value() as u64),
        ("MMAE_EVENT_ID_PUBLISHER_DEAD".into(), events::PUBLISHER_DEAD.as_value() as u64),
        ("MMAE_EVENT_ID_MAX_VALUE".into(), events::MAX_ID as u64),
    ];
    for (topic, q) in [
        ("SCAN", Qos::SCAN),
        ("CMD_VEL", Qos::CMD_VEL),
        ("ODOM", Qos::ODOM),
        ("STATUS", Qos::STATUS),
        ("GROUND_TRUTH", Qos::GROUND_TRUTH),
    ] {
        for (setting, value) in [
            ("HISTORY_SIZE", q.history_size),
            ("SUBSCRIBER_MAX_BUFFER_SIZE", q.subscriber_max_buffer_size),
            ("SUBSCRIBER_MAX_BORROWED_SAMPLES", q.subscriber_max_borrowed_samples),
            ("PUBLISHER_MAX_LOANED_SAMPLES", q.publisher_max_loaned_samples),
            ("MAX_PUBLISHERS", q.max_publishers),
            ("MAX_SUBSCRIBERS", q.max_subscribers),
            ("MAX_NODES", q.max_nodes),
            ("ENABLE_SAFE_OVERFLOW", q.enable_safe_overflow as usize),
        ] {
            v.push((format!("MMAE_QOS_{topic}_{setting}"), value as u64));
        }
    }
    for (prefix, names) in [
        ("MMAE_SCAN_FLAG_", scan_flags::NAMES),
        ("MMAE_CMD_FLAG_", cmd_flags::NAMES),
        ("MMAE_ODOM_FLAG_", odom_flags::NAMES),
        ("MMAE_STATUS_FLAG_", status_flags::NAMES),
        ("MMAE_TRUTH_FLAG_", truth_flags::NAMES),
    ] {
        for &(bit, name) in names {
            v.push((format!("{prefix}{name}"), bit as u64));
        }
    }
    for mode in ControlMode::ALL {
        v.push((format!("MMAE_CONTROL_MODE_{}", mode.name().to_uppercase()), mode as u64));
    }
    for state in LifecycleState::ALL {
        v.push((format!("MMAE_LIFECYCLE_{}", state.name().to_uppercase()), state as u64));
    }
    v
}

fn header_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("include")
}

/// The C program, and the output the Rust definitions say it must print.
fn program_and_expected_output() -> (String, Vec<String>) {
    let mut c = String::from("#include <stddef.h>\n#include <stdio.h>\n#include \"mmae_ipc.h\"\n\nint main(void) {\n");
    let mut expected = Vec::new();
    for l in layouts() {
        let t = l.c_type;
        writeln!(c, "    printf(\"size {t} %zu\\n\", sizeof({t}));").unwrap();
        writeln!(c, "    printf(\"align {t} %zu\\n\", _Alignof({t}));").unwrap();
        expected.push(format!("size {t} {}", l.size));
        expected.push(format!("align {t} {}", l.align));
        for (field, offset, size) in &l.fields {
            writeln!(
                c,
                "    printf(\"field {t}.{field} %zu %zu\\n\", offsetof({t}, {field}), sizeof((({t} *)0)->{field}));"
            )
            .unwrap();
            expected.push(format!("field {t}.{field} {offset} {size}"));
        }
    }
    for (name, value) in string_constants() {
        writeln!(c, "    printf(\"string {name} [%s]\\n\", {name});").unwrap();
        expected.push(format!("string {name} [{value}]"));
    }
    for (name, value) in integer_constants() {
        writeln!(c, "    printf(\"int {name} %llu\\n\", (unsigned long long)({name}));").unwrap();
        expected.push(format!("int {name} {value}"));
    }
    c.push_str("    return 0;\n}\n");
    (c, expected)
}

/// Lines keyed by their first two words (`size T`, `field T.f`, `int NAME`, ...).
fn by_key<'a>(lines: impl Iterator<Item = &'a str>) -> BTreeMap<String, &'a str> {
    lines.map(|line| (line.split(' ').take(2).collect::<Vec<_>>().join(" "), line)).collect()
}

#[test]
fn rust_structs_have_no_implicit_padding() {
    for l in layouts() {
        let total: usize = l.fields.iter().map(|f| f.2).sum();
        assert_eq!(total, l.size, "{}: fields cover {total} of {} bytes", l.c_type, l.size);
        let mut end = 0;
        for (name, offset, size) in &l.fields {
            assert_eq!(*offset, end, "{}.{name} is not right after the previous field", l.c_type);
            end = offset + size;
        }
    }
}

#[test]
fn every_header_define_is_checked() {
    let header = std::fs::read_to_string(header_dir().join("mmae_ipc.h")).unwrap();
    let checked: Vec<String> = string_constants()
        .into_iter()
        .map(|(n, _)| n.to_string())
        .chain(integer_constants().into_iter().map(|(n, _)| n))
        .collect();
    for line in header.lines() {
        let Some(rest) = line.trim_start().strip_prefix("#define ") else { continue };
        let name = rest.split(|c: char| c.is_whitespace() || c == '(').next().unwrap_or_default();
        if name == "MMAE_IPC_H" || name == "MMAE_STATIC_ASSERT" {
            continue;
        }
        assert!(checked.iter().any(|c| c == name), "{name} in mmae_ipc.h has no Rust counterpart in this test");
    }
}

#[test]
fn c_header_matches_rust_layout_and_constants() {
    let (program, expected) = program_and_expected_output();
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("c_layout-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let source = dir.join("layout.c");
    let binary = dir.join("layout");
    std::fs::write(&source, &program).unwrap();

    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_string());
    let compiled = Command::new(&cc)
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I"])
        .arg(header_dir())
        .arg(&source)
        .arg("-o")
        .arg(&binary)
        .output()
        .unwrap_or_else(|e| panic!("cannot run the C compiler {cc:?} (set CC to another): {e}"));
    assert!(
        compiled.status.success(),
        "{cc} failed on {}:\n{}",
        source.display(),
        String::from_utf8_lossy(&compiled.stderr)
    );

    let run = Command::new(&binary).output().unwrap();
    assert!(run.status.success());
    let stdout = String::from_utf8(run.stdout).unwrap();
    let got = by_key(stdout.lines());
    let want = by_key(expected.iter().map(String::as_str));

    let mut problems = Vec::new();
    for (key, want_line) in &want {
        match got.get(key) {
            Some(got_line) if got_line == want_line => {}
            Some(got_line) => problems.push(format!("C says `{got_line}`, Rust says `{want_line}`")),
            None => problems.push(format!("C printed nothing for `{want_line}`")),
        }
    }
    assert!(problems.is_empty(), "mmae_ipc.h and the Rust definitions differ:\n{}", problems.join("\n"));
    assert_eq!(got.len(), want.len(), "the C program printed {} lines, expected {}", got.len(), want.len());

    std::fs::remove_dir_all(&dir).unwrap();
}
