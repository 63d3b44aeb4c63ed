//! `teleskill lcm …`: doctor (multicast set-up check with the exact fix), log-to-csv (demonstrations and
//! generic CSV from LCM logs), spy (lcm-spy with teleskill's types), types (names and fingerprints).

use std::ffi::CString;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use teleskill_lcm::convert::{demo_csv, fields_csv, Window};
use teleskill_lcm::transport::DEFAULT_URL;
use teleskill_lcm::{AnyMessage, Lcm, LcmMessage, Log, RobotState, ALL_TYPES, LCM_SOURCES};

const USAGE: &str = "teleskill lcm — LCM messages, logs and tools

usage:
  teleskill lcm doctor [--url URL]          check multicast route, TTL, buffers and a loopback publish/receive;
                                            prints the exact fix for each failed check (exit 1 on failure)
  teleskill lcm log-to-csv LOG --channel C [--out FILE] [--format auto|demo|fields] [--from S] [--to S]
                                            demo: t,x,y,z,qw,qx,qy,qz for `dmp fit --demo` (from
                                            demonstration_sample_t or robot_state_t); fields: one column per field
  teleskill lcm spy [--url URL] [--jar-dir DIR] [--build-jar-only]
                                            lcm-spy with a jar of teleskill's types (lcm-gen -j + javac)
  teleskill lcm types                       teleskill's LCM types and fingerprints
  teleskill lcm bench [--url URL] [--stream-seconds S] [--publisher-cpu same|N]
                                            encode / queue push / publish timings (bench/lcm_vs_lcmgen.sh
                                            runs it beside lcm-gen's C encoder and liblcm's C publisher)
";

/// Entry point of `teleskill lcm …`.
pub fn run(argv: &[String]) -> Result<(), String> {
    match argv.first().map(String::as_str) {
        Some("doctor") => doctor(&argv[1..]),
        Some("log-to-csv") => log_to_csv(&argv[1..]),
        Some("spy") => spy(&argv[1..]),
        Some("bench") => bench(&argv[1..]),
        Some("types") => {
            for (name, fp) in ALL_TYPES {
                println!("{name} 0x{fp:016x}");
            }
            Ok(())
        }
        Some("-h") | Some("--help") | Some("help") | None => {
            print!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown lcm command '{other}'\n\n{USAGE}")),
    }
}

/// `--name value` options plus positional arguments; `switches` take no value.
struct Opts {
    values: Vec<(String, String)>,
    switches: Vec<String>,
    positional: Vec<String>,
}

impl Opts {
    fn parse(argv: &[String], names: &[&str], switches: &[&str]) -> Result<Opts, String> {
        let mut o = Opts { values: Vec::new(), switches: Vec::new(), positional: Vec::new() };
        let mut it = argv.iter();
        while let Some(a) = it.next() {
            if crate::args::is_help_flag(a) {
                let mut text = String::from("options:\n");
                for n in names {
                    text.push_str(&format!("  --{n} VALUE\n"));
                }
                for s in switches {
                    text.push_str(&format!("  --{s}\n"));
                }
                text.push_str("  -h, --help   print this help and exit\n");
                return Err(crate::args::help(&text));
            }
            match a.strip_prefix("--") {
                Some(n) if switches.contains(&n) => o.switches.push(n.to_string()),
                Some(n) if names.contains(&n) => {
                    let v = it.next().ok_or_else(|| format!("--{n} needs a value"))?;
                    o.values.push((n.to_string(), v.clone()));
                }
                Some(n) => {
                    let all: Vec<String> = names.iter().chain(switches).map(|f| format!("--{f}")).collect();
                    return Err(format!("unknown option --{n} (accepted: {})", all.join(", ")));
                }
                None => o.positional.push(a.clone()),
            }
        }
        Ok(o)
    }
    fn get(&self, n: &str) -> Option<&str> {
        self.values.iter().rev().find(|(k, _)| k == n).map(|(_, v)| v.as_str())
    }
    fn has(&self, n: &str) -> bool {
        self.switches.iter().any(|s| s == n)
    }
    fn seconds(&self, n: &str) -> Result<Option<f64>, String> {
        match self.get(n) {
            None => Ok(None),
            Some(v) => match v.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(Some(x)),
                _ => Err(format!("--{n} '{v}' is not a finite number of seconds")),
            },
        }
    }
}

// ---------------------------------------------------------------- log-to-csv

fn log_to_csv(argv: &[String]) -> Result<(), String> {
    let o = Opts::parse(argv, &["channel", "out", "format", "from", "to"], &[])?;
    let [log] = o.positional.as_slice() else {
        return Err(format!("log-to-csv needs exactly one LOG file\n\n{USAGE}"));
    };
    let channel = o.get("channel").ok_or("--channel is required")?;
    let window = Window { from: o.seconds("from")?, to: o.seconds("to")? };
    if let (Some(f), Some(t)) = (window.from, window.to) {
        if f > t {
            return Err(format!("--from {f} is after --to {t}"));
        }
    }
    let events = read_log(log)?;
    let format = o.get("format").unwrap_or("auto");
    let demo_type = |data: &[u8]| {
        matches!(AnyMessage::decode(data), Ok(AnyMessage::DemonstrationSample(_)) | Ok(AnyMessage::RobotState(_)))
    };
    let as_demo = match format {
        "demo" => true,
        "fields" => false,
        "auto" => events.iter().find(|e| e.channel == channel).is_some_and(|e| demo_type(&e.data)),
        other => return Err(format!("--format '{other}': use auto, demo or fields")),
    };
    if !as_demo && (window.from.is_some() || window.to.is_some()) {
        return Err("--from/--to apply to the demo format only".into());
    }
    let csv = if as_demo { demo_csv(events, channel, window) } else { fields_csv(events, channel) }.map_err(|e| format!("{log}: {e}"))?;
    match o.get("out") {
        Some(path) => std::fs::write(path, csv).map_err(|e| format!("{path}: {e}")),
        None => {
            print!("{csv}");
            Ok(())
        }
    }
}

fn read_log(log: &str) -> Result<Vec<teleskill_lcm::LogEvent>, String> {
    if !Path::new(log).is_file() {
        return Err(format!("{log}: no such log file"));
    }
    Ok(Log::open_read(log).map_err(|e| e.to_string())?.collect())
}

/// The demonstration CSV (`t,x,y,z,qw,qx,qy,qz`) of the `demonstration_sample_t` or `robot_state_t`
/// events on `channel` of the LCM log `log`, inside `[from, to]` [s] — what `lcm log-to-csv
/// --format demo` writes, for `dmp fit --log`. Errors name the log, the channel and the problem
/// (no such file, no events on the channel, another type on it, nothing inside the window).
pub fn demo_csv_from_log(log: &str, channel: &str, from: Option<f64>, to: Option<f64>) -> Result<String, String> {
    for (flag, v) in [("from", from), ("to", to)] {
        if v.is_some_and(|x| !x.is_finite()) {
            return Err(format!("--{flag}: not a finite number of seconds"));
        }
    }
    if let (Some(f), Some(t)) = (from, to) {
        if f > t {
            return Err(format!("--from {f} is after --to {t}"));
        }
    }
    let events = read_log(log)?;
    demo_csv(events, channel, Window { from, to }).map_err(|e| format!("{log}: {e}"))
}

// ---------------------------------------------------------------- doctor

fn url_ttl(url: &str) -> Option<u32> {
    let query = url.split_once('?')?.1;
    query.split('&').find_map(|kv| kv.strip_prefix("ttl=")).and_then(|v| v.parse().ok())
}

fn url_group(url: &str) -> Option<[u8; 4]> {
    let rest = url.strip_prefix("udpm://")?;
    let host = rest.split(['?', ':']).next().filter(|h| !h.is_empty()).unwrap_or("239.255.76.67");
    let v: Vec<u8> = host.split('.').map(|p| p.parse().ok()).collect::<Option<_>>()?;
    v.try_into().ok()
}

/// The interface of the most specific IPv4 route covering `addr` (/proc/net/route, little-endian hex).
fn route_for(addr: [u8; 4]) -> Option<(String, u32)> {
    let text = std::fs::read_to_string("/proc/net/route").ok()?;
    let a = u32::from_le_bytes(addr);
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            let dest = u32::from_str_radix(f.get(1)?, 16).ok()?;
            let mask = u32::from_str_radix(f.get(7)?, 16).ok()?;
            (a & mask == dest).then(|| (f[0].to_string(), mask.count_ones()))
        })
        .max_by_key(|(_, bits)| *bits)
}

fn doctor(argv: &[String]) -> Result<(), String> {
    let o = Opts::parse(argv, &["url"], &[])?;
    let env_url = std::env::var("LCM_DEFAULT_URL").ok();
    let url = o.get("url").map(str::to_string).or(env_url.clone()).unwrap_or_else(|| DEFAULT_URL.to_string());
    println!("teleskill lcm doctor — URL {url}{}", if o.get("url").is_none() && env_url.is_some() { " (from LCM_DEFAULT_URL)" } else { "" });
    let mut failed = 0;
    let mut fail = |what: &str, fix: &str| {
        failed += 1;
        println!("FAIL {what}\n     fix: {fix}");
    };
    let udpm = url.starts_with("udpm://");
    let ttl = url_ttl(&url).unwrap_or(0);
    if udpm {
        match url_group(&url) {
            None => fail(&format!("cannot read a multicast group from '{url}'"), "use udpm://239.255.76.67:7667?ttl=0"),
            Some(g) => {
                let gs = format!("{}.{}.{}.{}", g[0], g[1], g[2], g[3]);
                match route_for(g) {
                    None => fail(
                        &format!("no route for the multicast group {gs}: liblcm cannot start"),
                        "sudo ip route add 224.0.0.0/4 dev lo     # this host only (ttl=0); use your network interface instead of lo to reach other hosts",
                    ),
                    Some((iface, bits)) => {
                        println!("ok   multicast group {gs} routes via {iface} (/{bits} route)");
                        if iface == "lo" && ttl > 0 {
                            fail(
                                &format!("ttl={ttl} asks for other hosts, but the route is on lo"),
                                "sudo ip route replace 224.0.0.0/4 dev <your interface>   (or use ttl=0 for this host only)",
                            );
                        }
                    }
                }
            }
        }
        if ttl == 0 {
            println!("ok   ttl=0: messages stay on this host (use ?ttl=1 to reach the local network)");
        } else {
            println!("ok   ttl={ttl}: messages leave this host");
        }
        if let Some(rmem) = std::fs::read_to_string("/proc/sys/net/core/rmem_max").ok().and_then(|s| s.trim().parse::<u64>().ok()) {
            if rmem < 2 * 1024 * 1024 {
                println!(
                    "warn receive buffer limit net.core.rmem_max = {rmem} B: large (fragmented) messages may be dropped\n     fix: sudo sysctl -w net.core.rmem_max=2097152 net.core.rmem_default=2097152"
                );
            } else {
                println!("ok   net.core.rmem_max = {rmem} B");
            }
        }
    }
    match loopback(&url) {
        Ok(d) => println!("ok   loopback publish/receive of teleskill.robot_state_t in {:.1} ms", d.as_secs_f64() * 1e3),
        Err(e) => fail(
            &format!("loopback publish/receive: {e}"),
            if udpm {
                "sudo ip route add 224.0.0.0/4 dev lo   (no route), and let UDP port 7667 through the firewall (e.g. sudo iptables -I INPUT -p udp --dport 7667 -j ACCEPT)"
            } else {
                "check the URL (udpm://group:port?ttl=N, file:///path?mode=w, memq://)"
            },
        ),
    }
    if failed > 0 {
        return Err(format!("{failed} check(s) failed"));
    }
    println!("all checks passed");
    Ok(())
}

fn loopback(url: &str) -> Result<Duration, String> {
    let mut lcm = Lcm::new(Some(url)).map_err(|e| e.to_string())?;
    let channel = format!("TELESKILL_DOCTOR_{}", std::process::id());
    let got = std::sync::Arc::new(std::sync::Mutex::new(None));
    let g = got.clone();
    lcm.subscribe_message::<RobotState, _>(&channel, move |_, m, _| *g.lock().unwrap() = Some(m)).map_err(|e| e.to_string())?;
    let probe = RobotState { utime: 4242, status_code: std::process::id() as i32, ..Default::default() };
    let mut buf = vec![0u8; probe.encoded_size().map_err(|e| e.to_string())?];
    let c = CString::new(channel).unwrap();
    let start = Instant::now();
    lcm.publish_message(&c, &probe, &mut buf).map_err(|e| e.to_string())?;
    while start.elapsed() < Duration::from_secs(2) {
        lcm.handle_timeout(100).map_err(|e| e.to_string())?;
        if let Some(m) = got.lock().unwrap().take() {
            let m = m.map_err(|e| e.to_string())?;
            if m.utime != probe.utime || m.status_code != probe.status_code {
                return Err("received a different message than was sent".into());
            }
            return Ok(start.elapsed());
        }
    }
    Err("the message sent was not received within 2 s".into())
}

// ---------------------------------------------------------------- spy

fn find_in_path(tool: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join(tool)).find(|p| p.is_file())
}

fn find_jdk_tool(tool: &str) -> Option<PathBuf> {
    if let Some(home) = std::env::var_os("JAVA_HOME") {
        let p = Path::new(&home).join("bin").join(tool);
        if p.is_file() {
            return Some(p);
        }
    }
    find_in_path(tool)
}

/// lcm.jar of the pip wheel (`<site-packages>/share/java/lcm.jar`) or Debian's.
fn find_lcm_jar() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("LCM_JAR") {
        return Some(PathBuf::from(p));
    }
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let code = "import lcm, os; print(os.path.dirname(os.path.dirname(os.path.abspath(lcm.__file__))))";
    if let Ok(out) = Command::new(python).args(["-c", code]).output() {
        let p = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim()).join("share/java/lcm.jar");
        if out.status.success() && p.is_file() {
            return Some(p);
        }
    }
    ["/usr/share/java/lcm.jar", "/usr/local/share/java/lcm.jar"].iter().map(PathBuf::from).find(|p| p.is_file())
}

fn run_tool(cmd: &mut Command) -> Result<(), String> {
    let out = cmd.output().map_err(|e| format!("{:?}: {e}", cmd.get_program()))?;
    if !out.status.success() {
        return Err(format!("{:?} failed: {}", cmd.get_program(), String::from_utf8_lossy(&out.stderr)));
    }
    Ok(())
}

/// Builds `teleskill_lcm_types.jar` (lcm-gen -j over the embedded .lcm files, javac, jar) in `dir`.
fn build_jar(dir: &Path) -> Result<PathBuf, String> {
    let javac = find_jdk_tool("javac").ok_or(
        "no JDK found: lcm-spy needs teleskill's types compiled by javac. Install a JDK (Debian: apt install default-jdk-headless) or set JAVA_HOME",
    )?;
    let jar_tool = javac.with_file_name("jar");
    let jar_tool = if jar_tool.is_file() { jar_tool } else { find_jdk_tool("jar").ok_or("the JDK has javac but no `jar` tool")? };
    let lcm_gen = find_in_path("lcm-gen").ok_or("lcm-gen not found: pip install lcm")?;
    let lcm_jar = find_lcm_jar().ok_or("lcm.jar not found: pip install lcm (or set LCM_JAR)")?;
    let _ = std::fs::remove_dir_all(dir.join("build"));
    let (src, java, classes) = (dir.join("build/lcm"), dir.join("build/java"), dir.join("build/classes"));
    for d in [&src, &java, &classes] {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    let mut files = Vec::new();
    for (name, text) in LCM_SOURCES {
        let p = src.join(name);
        std::fs::write(&p, text).map_err(|e| format!("{}: {e}", p.display()))?;
        files.push(p);
    }
    run_tool(Command::new(&lcm_gen).arg("-j").arg("--jpath").arg(&java).args(&files))?;
    let mut sources = Vec::new();
    let mut stack = vec![java.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).map_err(|e| e.to_string())? {
            let p = e.map_err(|e| e.to_string())?.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "java") {
                sources.push(p);
            }
        }
    }
    run_tool(Command::new(&javac).arg("-nowarn").arg("-cp").arg(&lcm_jar).arg("-d").arg(&classes).args(&sources))?;
    let jar = dir.join("teleskill_lcm_types.jar");
    run_tool(Command::new(&jar_tool).arg("cf").arg(&jar).arg("-C").arg(&classes).arg("."))?;
    Ok(jar)
}

fn spy(argv: &[String]) -> Result<(), String> {
    let o = Opts::parse(argv, &["url", "jar-dir"], &["build-jar-only"])?;
    let dir = match o.get("jar-dir") {
        Some(d) => PathBuf::from(d),
        None => {
            let base = std::env::var_os("XDG_CACHE_HOME")
                .map(PathBuf::from)
                .or_else(|| std::env::var_os("HOME").map(|h| Path::new(&h).join(".cache")))
                .unwrap_or_else(std::env::temp_dir);
            base.join("teleskill/lcm-spy")
        }
    };
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let jar = build_jar(&dir)?;
    if o.has("build-jar-only") {
        println!("{}", jar.display());
        return Ok(());
    }
    let spy = find_in_path("lcm-spy").ok_or("lcm-spy not found: pip install lcm")?;
    let classpath = match std::env::var_os("CLASSPATH") {
        Some(c) if !c.is_empty() => format!("{}:{}", jar.display(), c.to_string_lossy()),
        _ => jar.display().to_string(),
    };
    let mut cmd = Command::new(spy);
    cmd.env("CLASSPATH", classpath);
    if let Some(url) = o.get("url") {
        cmd.arg("--lcm-url").arg(url);
    }
    eprintln!("teleskill: lcm-spy with {}", jar.display());
    let status = cmd.status().map_err(|e| format!("lcm-spy: {e}"))?;
    if !status.success() {
        return Err(format!("lcm-spy exited with {status}"));
    }
    Ok(())
}

// ---------------------------------------------------------------- bench

fn median_ns<F: FnMut()>(mut f: F, rounds: usize, batch: usize) -> f64 {
    for _ in 0..batch {
        f();
    }
    let mut v: Vec<f64> = (0..rounds)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..batch {
                f();
            }
            t.elapsed().as_nanos() as f64 / batch as f64
        })
        .collect();
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The robot_state_t the benchmarks encode (lcm-gen's C side fills the same values).
fn bench_state(i: i64) -> RobotState {
    let mut s = RobotState { utime: i, controller_mode: 2, status_code: 0, safety_flags: 0, ..Default::default() };
    for j in 0..7 {
        let x = j as f64 + 1.0;
        s.q[j] = 0.1 * x;
        s.q_d[j] = 0.2 * x;
        s.dq[j] = 0.3 * x;
        s.tau_j[j] = 0.4 * x;
        s.tau_j_d[j] = 0.5 * x;
        s.tau_ext_hat[j] = 0.6 * x;
    }
    for j in 0..16 {
        s.o_t_ee[j] = 0.01 * j as f64;
    }
    for j in 0..6 {
        s.o_f_ext_hat_k[j] = 0.7 * j as f64;
    }
    s
}

fn bench(argv: &[String]) -> Result<(), String> {
    let o = Opts::parse(argv, &["url", "stream-seconds", "publisher-cpu"], &[])?;
    let url = o.get("url").unwrap_or(DEFAULT_URL).to_string();
    let stream_s = o.seconds("stream-seconds")?.unwrap_or(0.0);
    // bounded before anything is sized from it: both tick kinds need samples, and an hour is plenty
    if stream_s != 0.0 && !(0.002..=3600.0).contains(&stream_s) {
        return Err(format!("--stream-seconds {stream_s}: expected 0 (no stream) or 0.002 … 3600 s"));
    }
    let mut state = bench_state(1);
    let mut buf = vec![0u8; 4096];
    let encode = median_ns(
        || {
            state.utime += 1;
            let n = std::hint::black_box(&state).encode(&mut buf).unwrap_or(0);
            std::hint::black_box(&buf[..n]);
        },
        200,
        2000,
    );
    println!("encode robot_state_t: {encode:.1} ns ({} bytes)", state.encoded_size().unwrap_or(0));
    let publisher = teleskill_lcm::Publisher::spawn(Some(&url), &["TELESKILL_BENCH_QUEUE"], 1 << 16).map_err(|e| e.to_string())?;
    let push = median_ns(
        || {
            state.utime += 1;
            std::hint::black_box(publisher.push(0, AnyMessage::RobotState(state.clone())));
        },
        50,
        200,
    );
    let _ = publisher.shutdown();
    println!("queue push robot_state_t: {push:.1} ns");
    let lcm = Lcm::new(Some(&url)).map_err(|e| e.to_string())?;
    let channel = CString::new("TELESKILL_BENCH").unwrap();
    let n = 100_000;
    let t = Instant::now();
    for i in 0..n {
        state.utime = i;
        lcm.publish_message(&channel, &state, &mut buf).map_err(|e| e.to_string())?;
    }
    let rate = n as f64 / t.elapsed().as_secs_f64();
    println!("encode+publish robot_state_t: {rate:.0} msg/s");
    let cpu = match o.get("publisher-cpu") {
        None => None,
        Some("same") => Some(None),
        Some(v) => Some(Some(v.parse::<usize>().map_err(|_| format!("--publisher-cpu {v}: expected `same` or a CPU number"))?)),
    };
    if stream_s > 0.0 {
        stream(&url, stream_s, cpu)?;
    }
    Ok(())
}

/// The 1 kHz stream of `lcm bench --stream-seconds S`: every tick runs the Panda's dynamics
/// pipeline twice (the work of a control step) and hands one `robot_state_t` to the publisher
/// thread. The push's cost to the loop is not only the call: the message's cache lines, last read
/// by the publisher thread on the other core, have to come back, and a later locked instruction
/// waits for those stores. So ticks alternate: even ticks push between the two pipelines (timed
/// together), odd ticks time the two pipelines and push after the timed region. The difference of
/// the medians is what a push adds to a control step; the call's own time is printed too.
/// Between ticks the loop sleeps (as a libfranka loop blocks in its read) and spins only the
/// last 100 µs. `cpu`: `Some(c)` pins this thread and the publisher thread to one core (`c`, or
/// `None` for the one this thread is on).
fn stream(url: &str, seconds: f64, cpu: Option<Option<usize>>) -> Result<(), String> {
    use teleskill::dynamics::{self, DynamicsData7};
    let model = teleskill::panda::panda();
    let mut data = DynamicsData7::new(&model).map_err(|e| e.to_string())?;
    let publisher = teleskill_lcm::Publisher::spawn(Some(url), &["TELESKILL_BENCH_STREAM"], 1024).map_err(|e| e.to_string())?;
    let shared = match cpu {
        Some(c) => {
            let c = c.or_else(teleskill_lcm::affinity::current_cpu).ok_or("the current CPU is unknown")?;
            teleskill_lcm::affinity::pin_current(c)?;
            format!("publisher thread and loop on CPU {}", publisher.pin_to_cpu(Some(c))?)
        }
        None => "publisher thread unpinned".to_string(),
    };
    let ticks = (seconds * 1000.0) as i64;
    let n = ticks as usize / 2 + 1;
    let (mut call_ns, mut with_ns, mut without_ns) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    let dq = [0.2, -0.3, 0.1, 0.4, -0.2, 0.5, -0.1];
    let mut work = |i: i64| -> Result<(), String> {
        let q = [0.3 + 1e-4 * (i % 100) as f64, -0.5, 0.2, -2.0, 0.4, 1.6, 0.7];
        dynamics::pipeline(&model, &mut data, std::hint::black_box(&q), &dq).map_err(|e| e.to_string())?;
        std::hint::black_box(&data.nullspace_t);
        Ok(())
    };
    let start = Instant::now();
    for i in 0..ticks {
        let deadline = start + Duration::from_micros(i as u64 * 1000);
        if let Some(idle) = deadline.checked_duration_since(Instant::now()).and_then(|d| d.checked_sub(Duration::from_micros(100))) {
            std::thread::sleep(idle);
        }
        while Instant::now() < deadline {
            std::hint::spin_loop();
        }
        let m = AnyMessage::RobotState(bench_state(i));
        let t0 = Instant::now();
        work(i)?;
        if i % 2 == 0 {
            let t1 = Instant::now();
            publisher.push(0, m);
            call_ns.push((Instant::now() - t1).as_nanos() as f64);
            work(i)?;
            with_ns.push((Instant::now() - t0).as_nanos() as f64);
        } else {
            work(i)?;
            without_ns.push((Instant::now() - t0).as_nanos() as f64);
            publisher.push(0, m);
        }
    }
    let stats = publisher.shutdown();
    let pct = |v: &mut Vec<f64>, p: f64| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[((v.len() - 1) as f64 * p) as usize]
    };
    let (with, without) = (pct(&mut with_ns, 0.5), pct(&mut without_ns, 0.5));
    println!(
        "1 kHz stream {seconds} s ({shared}): {ticks} ticks, published {}, dropped {}, failed {}; push call median {:.0} ns, p99 {:.0} ns, max {:.0} ns; \
         step with push median {with:.0} ns, without {without:.0} ns: added {:.0} ns",
        stats.published,
        stats.dropped,
        stats.failed,
        pct(&mut call_ns, 0.5),
        pct(&mut call_ns, 0.99),
        pct(&mut call_ns, 1.0),
        with - without
    );
    Ok(())
}
