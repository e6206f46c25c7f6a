//! Hardware in the loop over UDP (docs/hil.md): `amfc plant-server` and `amfc realtime --plant
//! udp:`. Every datagram goes to 127.0.0.1 with ports the OS picks, every process and loop is
//! bounded in time, and nothing checks a timing (CI has 2 shared cores): lockstep gives the
//! offline sampled run bit for bit, clock mode reports its figures, malformed and stale
//! datagrams are counted and ignored, the watchdog trips to 0 mA within N periods and recovers,
//! a signal on either end leaves no file and trips the other end's watchdog, and bad input
//! exits 2 with the address in the message.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read};
use std::net::UdpSocket;
use std::path::Path;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use amfc_core::observe::MemoryRecorder;
use amfc_core::scenario::{ControllerKind, Override, Scenario};
use serde_json::Value;

use crate::{amfc, arg, files_in, repo, run};

/// The longest any process of these tests may run.
const BOUND: Duration = Duration::from_secs(120);

/// A plant server started in the background, and the address it printed first.
struct Server {
    child: Child,
    stdout: BufReader<ChildStdout>,
    addr: String,
}

/// `amfc plant-server SCENARIO --bind 127.0.0.1:0 ARGS...`, once it printed its address.
fn start_server(scenario: &str, args: &[&str]) -> Server {
    let mut child = amfc()
        .args(["plant-server", scenario, "--bind", "127.0.0.1:0"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    // The first line, waited for in a thread so that the wait is bounded.
    let (tx, rx) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut line = String::new();
        stdout.read_line(&mut line).unwrap();
        tx.send(line).unwrap();
        stdout
    });
    let line = rx
        .recv_timeout(Duration::from_secs(60))
        .unwrap_or_else(|_| {
            child.kill().ok();
            panic!("the plant server printed no address");
        });
    let stdout = reader.join().unwrap();
    let addr = if args.contains(&"--json") {
        let v: Value = serde_json::from_str(&line).unwrap();
        v["address"].as_str().unwrap().to_string()
    } else {
        line.strip_prefix("listening on ")
            .unwrap_or_else(|| panic!("first line: {line:?}"))
            .trim()
            .to_string()
    };
    assert!(
        addr.starts_with("127.0.0.1:") && !addr.ends_with(":0"),
        "{addr}"
    );
    Server {
        child,
        stdout,
        addr,
    }
}

/// Waits for `child` (at most [`BOUND`], then kills it and fails): its exit code.
fn wait_bounded(child: &mut Child, what: &str) -> Option<i32> {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status.code();
        }
        if start.elapsed() > BOUND {
            child.kill().ok();
            panic!("{what} did not end within {BOUND:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

impl Server {
    /// Its exit code, the rest of its stdout and its stderr.
    fn finish(mut self) -> (Option<i32>, String, String) {
        let code = wait_bounded(&mut self.child, "the plant server");
        let mut out = String::new();
        self.stdout.read_to_string(&mut out).unwrap();
        let mut err = String::new();
        self.child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut err)
            .unwrap();
        (code, out, err)
    }
}

/// `amfc realtime SCENARIO --no-rt --quiet --controller K --plant udp:ADDR ARGS...`, bounded.
fn client(scenario: &str, controller: &str, addr: &str, args: &[&str]) -> crate::Output {
    let plant = format!("udp:{addr}");
    let mut child = amfc()
        .args([
            "realtime",
            scenario,
            "--no-rt",
            "--quiet",
            "--controller",
            controller,
            "--plant",
            &plant,
        ])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let code = wait_bounded(&mut child, "the realtime client");
    let o = child.wait_with_output().unwrap();
    crate::Output {
        code: code.unwrap_or(-1),
        stdout: String::from_utf8(o.stdout).unwrap(),
        stderr: String::from_utf8(o.stderr).unwrap(),
    }
}

/// The columns of a CSV by name, as f64 (an empty cell is NaN).
fn columns(path: &Path) -> HashMap<String, Vec<f64>> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let mut out: HashMap<String, Vec<f64>> =
        header.iter().map(|h| (h.clone(), Vec::new())).collect();
    for record in reader.records() {
        for (h, x) in header.iter().zip(record.unwrap().iter()) {
            out.get_mut(h).unwrap().push(x.parse().unwrap());
        }
    }
    out
}

fn header(path: &Path) -> Vec<String> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    reader.headers().unwrap().iter().map(String::from).collect()
}

/// The offline sampled run of the discrete controller `kind` (`Scenario::simulate_with`) of
/// `scenario` over `duration_s`, by column.
fn offline(scenario: &str, kind: ControllerKind, duration_s: f64) -> HashMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(repo().join(scenario)).unwrap();
    let set = Override::parse(&format!("simulation.duration_s={duration_s}")).unwrap();
    let s = Scenario::parse(&text, "offline", &[set]).unwrap();
    let mut controller = s.controller(kind).unwrap().unwrap();
    let mut rec = MemoryRecorder::new();
    s.simulate_with(&mut controller, &mut rec).unwrap();
    let names = [
        "t_s",
        "r_m_per_s",
        "v_m_per_s",
        "a_m_per_s2",
        "p_l_pa",
        "i_ma",
        "f_load_n",
        "v_meas_m_per_s",
        "a_meas_m_per_s2",
        "i_spool_ma",
    ];
    names
        .iter()
        .map(|n| (n.to_string(), rec.column(n).unwrap()))
        .collect()
}

fn assert_bits(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: rows");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(x.to_bits(), y.to_bits(), "{what}, row {k}: {x} vs {y}");
    }
}

/// One lockstep run of `controller` on `scenario` over `duration` s, both ends' CSVs in `dir`
/// (framing args `extra` on both ends); returns the two ends' columns.
fn lockstep_run(
    scenario: &str,
    controller: &str,
    duration: &str,
    dir: &Path,
    extra: &[&str],
) -> (HashMap<String, Vec<f64>>, HashMap<String, Vec<f64>>) {
    let plant_dir = dir.join("plant");
    let controller_dir = dir.join("controller");
    let mut server_args = vec![
        "--duration-s",
        duration,
        "--timeout-ms",
        "10000",
        "--quiet",
        "--out-dir",
        arg(&plant_dir),
    ];
    server_args.extend_from_slice(extra);
    let server = start_server(scenario, &server_args);
    let mut client_args = vec![
        "--lockstep",
        "--duration-s",
        duration,
        "--timeout-ms",
        "10000",
        "--out-dir",
        arg(&controller_dir),
    ];
    client_args.extend_from_slice(extra);
    let c = client(scenario, controller, &server.addr, &client_args);
    let (code, out, err) = server.finish();
    assert_eq!(c.code, 0, "client: {}{}", c.stdout, c.stderr);
    assert_eq!(code, Some(0), "server: {out}{err}");
    assert!(
        out.contains("watchdog (10 periods): never tripped"),
        "{out}"
    );
    assert!(
        c.stdout.contains("watchdog (10 periods): never tripped"),
        "{}",
        c.stdout
    );
    let name = Path::new(scenario).file_stem().unwrap().to_str().unwrap();
    let plant_csv = plant_dir.join(format!("{name}-plant-server.csv"));
    let controller_csv = controller_dir.join(format!("{name}-realtime-{controller}.csv"));
    assert_eq!(files_in(&plant_dir), [format!("{name}-plant-server.csv")]);
    assert_eq!(
        files_in(&controller_dir),
        [format!("{name}-realtime-{controller}.csv")]
    );
    (columns(&plant_csv), columns(&controller_csv))
}

#[test]
fn lockstep_across_udp_is_the_offline_sampled_run_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        ("scenarios/fig4a.toml", "amfc", ControllerKind::Amfc),
        ("scenarios/fig4a.toml", "pid", ControllerKind::Pid),
        ("scenarios/fig4a_real.toml", "amfc", ControllerKind::Amfc),
        ("scenarios/fig4a_real.toml", "hgmfc", ControllerKind::Hgmfc),
    ];
    for (i, (scenario, controller, kind)) in cases.into_iter().enumerate() {
        let dir = tmp.path().join(i.to_string());
        let (plant, ctrl) = lockstep_run(scenario, controller, "0.05", &dir, &[]);
        let reference = offline(scenario, kind, 0.05);
        let label = format!("{scenario} {controller}");
        // 1000 periods of one RK4 step and the sample at t = 0.05 s.
        assert_eq!(plant["t_s"].len(), 1001, "{label}");
        for name in [
            "v_m_per_s",
            "i_ma",
            "p_l_pa",
            "t_s",
            "r_m_per_s",
            "a_m_per_s2",
            "f_load_n",
        ] {
            assert_bits(
                &plant[name],
                &reference[name],
                &format!("{label}: plant {name}"),
            );
        }
        assert!(plant["watchdog"].iter().all(|&w| w == 0.0));
        // The controller's end: one row per period, what it read and commanded.
        for name in [
            "t_s",
            "r_m_per_s",
            "p_l_pa",
            "i_ma",
            "v_meas_m_per_s",
            "a_meas_m_per_s2",
        ] {
            assert_bits(
                &ctrl[name],
                &reference[name],
                &format!("{label}: controller {name}"),
            );
        }
        let real = scenario.contains("real");
        if real {
            // The real loop: the spool and what the sensing end sent (its acceleration NaN:
            // fig4a_real differentiates at the controller's end).
            assert_bits(&plant["i_spool_ma"], &reference["i_spool_ma"], "i_spool_ma");
            assert_bits(
                &plant["v_meas_m_per_s"],
                &reference["v_meas_m_per_s"],
                "v_meas",
            );
            assert!(plant["a_meas_m_per_s2"].iter().all(|a| a.is_nan()));
        }
        let expect_header: Vec<&str> = if real {
            vec![
                "t_s",
                "r_m_per_s",
                "v_m_per_s",
                "a_m_per_s2",
                "p_l_pa",
                "i_ma",
                "f_load_n",
                "v_meas_m_per_s",
                "a_meas_m_per_s2",
                "i_spool_ma",
                "watchdog",
            ]
        } else {
            vec![
                "t_s",
                "r_m_per_s",
                "v_m_per_s",
                "a_m_per_s2",
                "p_l_pa",
                "i_ma",
                "f_load_n",
                "watchdog",
            ]
        };
        let name = Path::new(scenario).file_stem().unwrap().to_str().unwrap();
        assert_eq!(
            header(&dir.join("plant").join(format!("{name}-plant-server.csv"))),
            expect_header
        );
    }
}

/// The AMFC at Fig. 4(a), whose `amfc run` is the sampled loop: the plant server's CSV has
/// `amfc run`'s values of its columns to the last bit.
#[test]
fn lockstep_amfc_at_fig4a_equals_amfc_run_and_raw_framing_too() {
    let tmp = tempfile::tempdir().unwrap();
    let o = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--quiet",
        "--set",
        "simulation.duration_s=0.02",
        "--set",
        "controllers=[\"amfc\"]",
        "--format",
        "csv",
        "--out-dir",
        arg(&tmp.path().join("run")),
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let offline = columns(&tmp.path().join("run/fig4a-amfc.csv"));
    for extra in [&[][..], &["--raw"][..]] {
        let dir = tmp
            .path()
            .join(if extra.is_empty() { "header" } else { "raw" });
        let (plant, ctrl) = lockstep_run("scenarios/fig4a.toml", "amfc", "0.02", &dir, extra);
        for name in ["v_m_per_s", "i_ma", "p_l_pa"] {
            assert_bits(&plant[name], &offline[name], &format!("{extra:?} {name}"));
        }
        assert_bits(&ctrl["i_ma"], &offline["i_ma"], "controller i_ma");
    }
}

#[test]
fn clock_mode_at_20_khz_for_1_s_reports_its_figures() {
    // The watchdogs are set past the run, so that a stalled shared machine changes figures,
    // never the outcome; the test checks what is reported, not how well the machine kept time.
    let server = start_server(
        "scenarios/fig4a.toml",
        &[
            "--mode",
            "clock",
            "--no-rt",
            "--duration-s",
            "1",
            "--watchdog-periods",
            "100000",
            "--json",
        ],
    );
    let c = client(
        "scenarios/fig4a.toml",
        "amfc",
        &server.addr,
        &[
            "--duration-s",
            "1",
            "--watchdog-periods",
            "100000",
            "--json",
        ],
    );
    let (code, out, err) = server.finish();
    assert_eq!(code, Some(0), "{out}{err}");
    let s: Value = serde_json::from_str(out.trim()).expect("one JSON line");
    assert_eq!(s["mode"], "clock");
    assert_eq!(s["periods"], 20_000);
    assert_eq!(s["periods_run"], 20_000);
    let t = &s["traffic"];
    let (applied, missing) = (
        t["applied"].as_u64().unwrap(),
        t["missing"].as_u64().unwrap(),
    );
    // Periods 0..=K each applied a command or missed one.
    assert_eq!(applied + missing, 20_001, "{t}");
    assert_eq!(t["malformed"]["total"], 0);
    assert_eq!(t["foreign"], 0);
    for key in ["lateness_us", "step_ns", "work_ns"] {
        let p = &s[key];
        let v: Vec<f64> = ["p50", "p99", "p999", "max"]
            .iter()
            .map(|q| p[q].as_f64().unwrap_or_else(|| panic!("{key}: {p}")))
            .collect();
        assert!(v.windows(2).all(|w| w[0] <= w[1]), "{key}: {p}");
    }
    assert!(s["response_us"].is_null());
    assert!(s["missed_deadlines"].as_u64().unwrap() <= 20_000);
    // The controller's end finished too, with its figures and its own counts.
    assert!(c.code == 0 || c.code == 1, "{}{}", c.stdout, c.stderr);
    let j: Value = serde_json::from_str(&c.stdout).expect("the client's JSON");
    for key in [
        "period_s",
        "periods",
        "missed_deadlines",
        "lateness_us",
        "compute_ns",
        "work_ns",
        "settings",
        "plant",
        "local",
        "lockstep",
        "raw",
        "round_trip_us",
        "traffic",
        "watchdog",
    ] {
        assert!(j.get(key).is_some(), "{key} in {j}");
    }
    assert_eq!(j["lockstep"], false);
    let ct = &j["traffic"];
    for key in ["lost", "late", "missing", "duplicate", "out_of_order"] {
        assert!(ct[key].is_u64(), "{key}: {ct}");
    }
    assert_eq!(ct["applied"], j["periods"]);
    // What the plant applied, the controller sent (on the loopback nothing is lost), and every
    // measurement the plant sent was received by the controller.
    assert!(ct["applied"].as_u64().unwrap() >= applied, "{ct} {t}");
    assert!(ct["received"].as_u64() <= t["sent"].as_u64(), "{ct} {t}");
    if c.code == 0 {
        // It answered the last period's measurement.
        assert_eq!(j["watchdog"]["tripped_at_end"], false);
    }
}

/// Sends `bytes` to `to`.
fn send(socket: &UdpSocket, to: &str, bytes: &[u8]) {
    socket.send_to(bytes, to).unwrap();
}

/// A command datagram of the format, written out byte by byte (independent of the CLI's
/// encoder).
fn command(seq: u64, i_ma: f64) -> Vec<u8> {
    let mut b = b"AMFC".to_vec();
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&2u16.to_le_bytes());
    b.extend_from_slice(&seq.to_le_bytes());
    b.extend_from_slice(&0f64.to_le_bytes());
    b.extend_from_slice(&i_ma.to_le_bytes());
    b
}

/// The next measurement: (seq, v_meas, watchdog), within 10 s.
fn measurement(socket: &UdpSocket) -> (u64, f64, bool) {
    socket
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut buf = [0u8; 256];
    let (n, _) = socket
        .recv_from(&mut buf)
        .expect("a measurement within 10 s");
    assert_eq!(n, 64);
    assert_eq!(&buf[0..8], &[b'A', b'M', b'F', b'C', 1, 0, 1, 0]);
    let f = |at: usize| f64::from_le_bytes(buf[at..at + 8].try_into().unwrap());
    let seq = u64::from_le_bytes(buf[8..16].try_into().unwrap());
    (seq, f(32), f(56) != 0.0)
}

#[test]
fn garbage_nan_and_stale_commands_are_counted_and_ignored_and_the_watchdog_trips_and_recovers() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    // 4000 periods; a missing command costs 100 ms until the watchdog (3 periods) trips, then
    // one controller period (so the tripped stretch lasts long enough to come back in).
    let server = start_server(
        "scenarios/fig4a.toml",
        &[
            "--duration-s",
            "0.2",
            "--timeout-ms",
            "100",
            "--watchdog-periods",
            "3",
            "--json",
            "--out-dir",
            arg(&out),
        ],
    );
    let addr = server.addr.clone();
    let c = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut hello = b"AMFC".to_vec();
    hello.extend_from_slice(&[1, 0, 3, 0]);
    hello.extend_from_slice(&[0; 16]);
    send(&c, &addr, &hello);
    assert_eq!(measurement(&c).0, 0);
    // Garbage of every kind: none is applied, each counted by its reason.
    let mut bad_version = command(0, 1.0);
    bad_version[4] = 9;
    let mut bad_kind = command(0, 1.0);
    bad_kind[6] = 7;
    let mut bad_magic = command(0, 1.0);
    bad_magic[0] = b'X';
    for bytes in [
        b"hello, plant".to_vec(),
        bad_magic,
        bad_version,
        bad_kind,
        command(0, 1.0)[..31].to_vec(),
        command(0, f64::NAN),
        command(0, f64::INFINITY),
    ] {
        send(&c, &addr, &bytes);
    }
    // A stranger's datagram is foreign.
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    send(&stranger, &addr, &command(0, 15.0));
    // Commands 0..=4 at 5 mA; a stale command and a duplicate between them.
    for k in 0..5u64 {
        send(&c, &addr, &command(k, 5.0));
        let (seq, _, watchdog) = measurement(&c);
        assert_eq!((seq, watchdog), (k + 1, false));
        if k == 2 {
            send(&c, &addr, &command(0, 9.0)); // stale: late, ignored
            send(&c, &addr, &command(2, 9.0)); // duplicate: measurement 3 again
            assert_eq!(measurement(&c).0, 3);
        }
    }
    // Quiet: periods 5, 6 hold 5 mA, period 7 trips the watchdog (0 mA), then 1 period each.
    let mut seen = Vec::new();
    let recovered_at = loop {
        let (seq, _, watchdog) = measurement(&c);
        seen.push((seq, watchdog));
        if watchdog && seq >= 12 {
            // Back: a command for this measurement (or, if the plant moved on, a late one
            // newer than the last applied) clears it.
            send(&c, &addr, &command(seq, 2.0));
            break seq;
        }
    };
    assert_eq!(seen[0], (6, false));
    assert_eq!(seen[1], (7, false));
    assert_eq!(seen[2], (8, true), "{seen:?}");
    // From here the controller answers every measurement until the end (the first ones were
    // sent while the watchdog still held: their commands are late, until it is in step).
    let mut last = recovered_at;
    let mut after = Vec::new();
    loop {
        let (seq, _, watchdog) = measurement(&c);
        if seq <= last {
            continue;
        }
        after.push((seq, watchdog));
        last = seq;
        send(&c, &addr, &command(seq, 2.0));
        if seq == 4000 {
            break;
        }
    }
    // Once clear, it stays clear.
    let clear = after.iter().position(|&(_, w)| !w).expect("recovered");
    assert!(after[clear..].iter().all(|&(_, w)| !w), "{after:?}");
    let (code, stdout, stderr) = server.finish();
    assert_eq!(code, Some(0), "{stdout}{stderr}");
    let j: Value = serde_json::from_str(stdout.trim()).unwrap();
    let t = &j["traffic"];
    let m = &t["malformed"];
    assert_eq!(
        (m["total"].as_u64(), m["size"].as_u64(), m["magic"].as_u64()),
        (Some(7), Some(2), Some(1)),
        "{m}"
    );
    assert_eq!(
        (
            m["version"].as_u64(),
            m["kind"].as_u64(),
            m["non_finite"].as_u64()
        ),
        (Some(1), Some(1), Some(2)),
        "{m}"
    );
    assert_eq!(t["foreign"], 1);
    assert!(t["late"].as_u64().unwrap() >= 1, "{t}");
    // Command 2 again; and the answer to the period the recovery applied to, if it was not 12.
    assert!(t["duplicate"].as_u64().unwrap() >= 1, "{t}");
    assert!(t["resent"].as_u64().unwrap() >= 1);
    assert_eq!(t["hellos"], 1);
    let w = &j["watchdog"];
    assert_eq!(w["periods"], 3);
    assert_eq!(w["trips"], 1);
    assert_eq!(w["first_trip_period"], 7);
    assert_eq!(w["tripped_at_end"], false);
    // The CSV: 5 mA through period 6 (held over 5 and 6), 0 mA from period 7 while tripped,
    // then the controller's 2 mA; the watchdog column says when.
    let csv = columns(&out.join("fig4a-plant-server.csv"));
    let (i, wd) = (&csv["i_ma"], &csv["watchdog"]);
    assert_eq!(i.len(), 4001);
    assert!(i[..7].iter().all(|&x| x == 5.0), "{:?}", &i[..8]);
    assert!(wd[..7].iter().all(|&x| x == 0.0));
    let back = wd.iter().rposition(|&x| x == 1.0).unwrap() + 1;
    assert!(i[7..back].iter().all(|&x| x == 0.0));
    assert!(wd[7..back].iter().all(|&x| x == 1.0));
    assert!(i[back..].iter().all(|&x| x == 2.0));
    assert!(wd[back..].iter().all(|&x| x == 0.0));
    assert_eq!(
        w["periods_tripped"].as_u64().unwrap(),
        (back - 7) as u64,
        "{w}"
    );
}

/// Sends SIGINT to `child`.
fn interrupt(child: &Child) {
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
}

/// Waits until `dir` has a file (a run's temporary CSV), at most 60 s.
fn wait_for_a_file(dir: &Path) {
    let start = Instant::now();
    while files_in(dir).is_empty() {
        assert!(start.elapsed() < Duration::from_secs(60), "nothing written");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[cfg(target_os = "linux")]
#[test]
fn ctrl_c_on_the_plant_leaves_no_file_and_trips_the_controllers_watchdog() {
    let tmp = tempfile::tempdir().unwrap();
    let (plant_dir, controller_dir) = (tmp.path().join("plant"), tmp.path().join("ctrl"));
    let server = start_server(
        "scenarios/fig4a.toml",
        &[
            "--duration-s",
            "600",
            "--out-dir",
            arg(&plant_dir),
            "--set",
            "simulation.record_every=1000",
        ],
    );
    let plant = format!("udp:{}", server.addr);
    let mut ctrl = amfc()
        .args([
            "realtime",
            "scenarios/fig4a.toml",
            "--no-rt",
            "--quiet",
            "--controller",
            "pid",
            "--plant",
            &plant,
            "--lockstep",
            "--duration-s",
            "600",
            "--timeout-ms",
            "300",
            "--set",
            "simulation.record_every=1000",
            "--out-dir",
            arg(&controller_dir),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_a_file(&controller_dir);
    std::thread::sleep(Duration::from_millis(300));
    interrupt(&server.child);
    let (code, out, err) = server.finish();
    assert_eq!(code, Some(130), "{out}{err}");
    assert!(err.contains("error: interrupted after "), "{err}");
    assert_eq!(files_in(&plant_dir), Vec::<String>::new());
    let code = wait_bounded(&mut ctrl, "the realtime client");
    let o = ctrl.wait_with_output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert_eq!(code, Some(1), "{stdout}{stderr}");
    assert!(
        stderr.contains("no measurement from the plant at ")
            && stderr.contains("within 300 ms: the watchdog sent 0 mA and stopped the run"),
        "{stderr}"
    );
    assert!(
        stdout.contains("watchdog (10 periods): tripped 1 time"),
        "{stdout}"
    );
    assert_eq!(files_in(&controller_dir), Vec::<String>::new());
}

#[cfg(target_os = "linux")]
#[test]
fn ctrl_c_on_the_controller_leaves_no_file_and_trips_the_plants_watchdog() {
    let tmp = tempfile::tempdir().unwrap();
    let (plant_dir, controller_dir) = (tmp.path().join("plant"), tmp.path().join("ctrl"));
    // 3 s of simulated time: the controller is stopped early; the plant's watchdog trips
    // after 3 periods of 20 ms and it runs the rest at one period each.
    let server = start_server(
        "scenarios/fig4a.toml",
        &[
            "--duration-s",
            "3",
            "--timeout-ms",
            "20",
            "--watchdog-periods",
            "3",
            "--json",
            "--set",
            "simulation.record_every=100",
            "--out-dir",
            arg(&plant_dir),
        ],
    );
    let plant = format!("udp:{}", server.addr);
    let mut ctrl = amfc()
        .args([
            "realtime",
            "scenarios/fig4a.toml",
            "--no-rt",
            "--quiet",
            "--controller",
            "amfc",
            "--plant",
            &plant,
            "--lockstep",
            "--duration-s",
            "3",
            "--set",
            "simulation.record_every=100",
            "--out-dir",
            arg(&controller_dir),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_a_file(&controller_dir);
    std::thread::sleep(Duration::from_millis(200));
    interrupt(&ctrl);
    let code = wait_bounded(&mut ctrl, "the realtime client");
    let o = ctrl.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(stderr.contains("no file was written"), "{stderr}");
    assert_eq!(files_in(&controller_dir), Vec::<String>::new());
    let (code, out, err) = server.finish();
    assert_eq!(code, Some(0), "{out}{err}");
    let j: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(j["watchdog"]["trips"], 1, "{}", j["watchdog"]);
    assert_eq!(j["watchdog"]["tripped_at_end"], true);
    let csv = columns(&plant_dir.join("fig4a-plant-server.csv"));
    assert_eq!(csv["watchdog"].last(), Some(&1.0));
    assert_eq!(csv["i_ma"].last(), Some(&0.0));
}

#[test]
fn a_peer_that_never_answers_ends_the_run_with_the_watchdog_figures() {
    let silent = UdpSocket::bind("127.0.0.1:0").unwrap();
    let peer = silent.local_addr().unwrap().to_string();
    let start = Instant::now();
    let server = start_server(
        "scenarios/fig4a.toml",
        &[
            "--peer",
            &peer,
            "--duration-s",
            "0.01",
            "--timeout-ms",
            "20",
            "--watchdog-periods",
            "2",
        ],
    );
    let (code, out, err) = server.finish();
    assert_eq!(code, Some(0), "{out}{err}");
    // Two timeouts, then 199 periods of one controller period each.
    assert!(start.elapsed() < Duration::from_secs(30));
    assert!(
        out.contains("watchdog (2 periods): tripped 1 time, first in period 1; 200 periods tripped; tripped at the end"),
        "{out}"
    );
    assert!(out.contains("periods missing 201"), "{out}");
    // The measurements went to the peer.
    silent
        .set_read_timeout(Some(Duration::from_secs(1)))
        .unwrap();
    let mut buf = [0u8; 128];
    assert_eq!(silent.recv_from(&mut buf).unwrap().0, 64);
    // Without --peer and without a controller: the wait ends.
    let server = start_server("scenarios/fig4a.toml", &["--wait-s", "0.2"]);
    let (code, _, err) = server.finish();
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("no valid datagram from a controller on 127.0.0.1:")
            && err.contains("within 0.2 s (--wait-s); no file was written"),
        "{err}"
    );
}

#[test]
fn bad_addresses_modes_and_ports_in_use_exit_2_naming_them() {
    let taken = UdpSocket::bind("127.0.0.1:0").unwrap();
    let taken = taken.local_addr().unwrap().to_string();
    let cases: Vec<(Vec<&str>, String)> = vec![
        (
            vec![
                "plant-server",
                "scenarios/fig4a.toml",
                "--bind",
                "localhost:9000",
            ],
            "--bind \"localhost:9000\" is not an address: expected IP:PORT".into(),
        ),
        (
            vec!["plant-server", "scenarios/fig4a.toml", "--bind", &taken],
            format!("--bind {taken}: cannot bind a UDP socket there: "),
        ),
        (
            vec![
                "plant-server",
                "scenarios/fig4a.toml",
                "--bind",
                "127.0.0.1:0",
                "--peer",
                "x",
            ],
            "--peer \"x\" is not an address".into(),
        ),
        (
            vec![
                "plant-server",
                "scenarios/fig4a.toml",
                "--bind",
                "127.0.0.1:0",
                "--mode",
                "fast",
            ],
            "invalid value 'fast' for '--mode <MODE>'".into(),
        ),
        (
            vec![
                "plant-server",
                "scenarios/fig4a.toml",
                "--bind",
                "127.0.0.1:0",
                "--watchdog-periods",
                "0",
            ],
            "invalid value '0' for '--watchdog-periods <N>'".into(),
        ),
        (
            vec![
                "plant-server",
                "scenarios/fig4a.toml",
                "--bind",
                "127.0.0.1:0",
                "--wait-s",
                "nan",
            ],
            "--wait-s must be finite, > 0 and <= 86400 s (got NaN)".into(),
        ),
        (
            vec![
                "plant-server",
                "scenarios/fig4a.toml",
                "--bind",
                "127.0.0.1:0",
                "--duration-s",
                "-1",
            ],
            "--duration-s must be finite, > 0 and <= 3600 s (got -1)".into(),
        ),
        (
            vec![
                "plant-server",
                "scenarios/fig4a.toml",
                "--bind",
                "127.0.0.1:0",
                "--set",
                "plant.mass_kg=-1",
            ],
            "plant.mass_kg".into(),
        ),
        (
            vec![
                "realtime",
                "scenarios/fig4a.toml",
                "--controller",
                "amfc",
                "--plant",
                "127.0.0.1:9",
            ],
            "--plant \"127.0.0.1:9\": expected udp:IP:PORT, like udp:127.0.0.1:9000".into(),
        ),
        (
            vec![
                "realtime",
                "scenarios/fig4a.toml",
                "--controller",
                "amfc",
                "--plant",
                "udp:127.0.0.1:0",
            ],
            "port 0 names no plant".into(),
        ),
        (
            vec![
                "realtime",
                "scenarios/fig4a.toml",
                "--controller",
                "amfc",
                "--plant",
                "udp:127.0.0.1:9",
                "--bind",
                &taken,
            ],
            format!("--bind {taken}: cannot bind a UDP socket there: "),
        ),
        (
            vec![
                "realtime",
                "scenarios/fig4a.toml",
                "--controller",
                "amfc",
                "--lockstep",
            ],
            "the following required arguments were not provided".into(),
        ),
    ];
    for (args, expect) in cases {
        let o = run(&args);
        assert_eq!(o.code, 2, "{args:?}: {}{}", o.stdout, o.stderr);
        assert!(o.stderr.contains(&expect), "{args:?}: {}", o.stderr);
        assert!(!o.stdout.contains("listening on"), "{args:?}");
    }
}

#[test]
fn plant_server_help() {
    crate::snap::snapshot!("plant_server_help", amfc().args(["plant-server", "--help"]));
}
