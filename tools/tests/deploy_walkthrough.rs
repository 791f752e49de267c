//! The deploy walkthrough, `tools/deploy/README.md`, run as written against the rig, so that
//! it cannot drift from the programs (issue 25 items 1–4, 13).
//!
//! Every command block after a `<!-- walkthrough: run … -->` marker runs, line by line, in
//! `sh`, in a fresh temporary directory, in the README's order, with the marker's `stdin`
//! (`|` = a line end), and must end with its `exit` code (default 0) and print each `expect`.
//! The block after `<!-- walkthrough: edit FILE -->` is what the technician writes: each of
//! its keys must replace a `# KEY = …` line the template leaves for it (with the rig's own
//! measured values where the README shows examples: `servo-tools rig --write-config` knows
//! them exactly).
//! The mapping of the lab PC to the rig, the only differences from the README:
//! - `/etc/servo`, `/var/lib/servo`, `/run/servo`, `/var/log/servo` and `/tmp` are
//!   directories under the temporary one (`/etc/servo` and `/tmp` made here; the latch's
//!   directory is left for servo to make, and `/run/servo`, which only the running unit
//!   has, is not made);
//! - `sudo -u servo` is left out: the test runs as its own user;
//! - after the first check (`--print-config`, refused as the template is), the config's
//!   `serial.path` and camera are the rig's PTY and socket (`camera.backend = "sim"`), and
//!   `[realtime]` is off (a test must not take SCHED_FIFO on a shared machine);
//! - the rig's controller holds position 1 taught at the start pose (the walkthrough's
//!   `HE 1`).
//!
//! Also checked: the unit, the template and the README's table agree (paths, directories,
//! the serial device, the values that differ from the program's defaults).
//! Waits are the children's own ends (a bounded run each), never sleeps.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

const TOOLS: &str = env!("CARGO_BIN_EXE_servo-tools");
const DEPLOY: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/deploy");

/// The lab PC's directories the walkthrough uses. `/tmp/` first: the temporary directory
/// that stands in for them is itself under /tmp, and each replacement is one pass.
const LAB_DIRS: [&str; 5] = [
    "/tmp/",
    "/etc/servo",
    "/var/lib/servo",
    "/run/servo",
    "/var/log/servo",
];

fn deploy_file(name: &str) -> String {
    std::fs::read_to_string(Path::new(DEPLOY).join(name)).expect("deploy file")
}

/// The `servo` binary next to `servo-tools` (`cargo test` builds both).
fn bin_dir() -> PathBuf {
    let dir = Path::new(TOOLS).parent().expect("bin dir").to_path_buf();
    assert!(
        dir.join("servo").exists(),
        "{} missing: cargo build --bin servo first",
        dir.join("servo").display()
    );
    dir
}

/// A marked block of the README.
#[derive(Debug)]
struct Step {
    /// `run`, or `edit` and the file.
    edit: Option<String>,
    exit: i32,
    stdin: String,
    expect: Vec<String>,
    /// The fenced block's lines.
    body: Vec<String>,
}

/// `key=value`, `key="value with \" and spaces"` and bare words of a marker.
fn tokens(s: &str) -> Vec<(String, Option<String>)> {
    let mut out = Vec::new();
    let mut chars = s.chars().peekable();
    loop {
        while chars.peek() == Some(&' ') {
            chars.next();
        }
        let Some(_) = chars.peek() else {
            return out;
        };
        let mut key = String::new();
        while let Some(&c) = chars.peek() {
            if c == ' ' || c == '=' {
                break;
            }
            key.push(c);
            chars.next();
        }
        if chars.peek() != Some(&'=') {
            out.push((key, None));
            continue;
        }
        chars.next();
        let mut value = String::new();
        if chars.peek() == Some(&'"') {
            chars.next();
            while let Some(c) = chars.next() {
                match c {
                    '\\' => value.extend(chars.next()),
                    '"' => break,
                    c => value.push(c),
                }
            }
        } else {
            while let Some(&c) = chars.peek() {
                if c == ' ' {
                    break;
                }
                value.push(c);
                chars.next();
            }
        }
        out.push((key, Some(value)));
    }
}

fn steps(readme: &str) -> Vec<Step> {
    let lines: Vec<&str> = readme.lines().collect();
    let mut steps = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let Some(marker) = line.trim().strip_prefix("<!-- walkthrough:") else {
            continue;
        };
        let marker = marker.strip_suffix("-->").expect("a marker on one line");
        let mut step = Step {
            edit: None,
            exit: 0,
            stdin: String::new(),
            expect: Vec::new(),
            body: Vec::new(),
        };
        let mut toks = tokens(marker).into_iter();
        match toks.next() {
            Some((w, None)) if w == "run" => {}
            Some((w, None)) if w == "edit" => step.edit = toks.next().map(|(f, _)| f),
            other => panic!("line {}: marker {other:?}", i + 1),
        }
        for (key, value) in toks {
            let value = value.unwrap_or_else(|| panic!("line {}: {key} without value", i + 1));
            match key.as_str() {
                "exit" => step.exit = value.parse().expect("exit code"),
                "stdin" => step.stdin = value.replace('|', "\n") + "\n",
                "expect" => step.expect.push(value),
                other => panic!("line {}: unknown marker key {other}", i + 1),
            }
        }
        assert!(
            lines.get(i + 1).is_some_and(|l| l.starts_with("```")),
            "line {}: a fenced block follows its marker",
            i + 1
        );
        step.body = lines[i + 2..]
            .iter()
            .take_while(|l| !l.starts_with("```"))
            .map(|l| l.to_string())
            .collect();
        steps.push(step);
    }
    steps
}

/// The rig, started with `--write-config`: its paths and the servo config it wrote.
struct Rig {
    child: Child,
    serial: String,
    camera: String,
    written: toml::Table,
}

impl Rig {
    fn start(dir: &Path) -> Rig {
        let rig_cfg = dir.join("rig.toml");
        // The walkthrough's `HE 1`: position 1 taught at the start pose.
        std::fs::write(
            &rig_cfg,
            "[controller.taught]\nnumber = 1\njoints = [0.0, 30.0, 90.0, 0.0, 0.0]\n",
        )
        .expect("rig config");
        let written = dir.join("rig-servo.toml");
        let mut child = Command::new(TOOLS)
            .args(["rig", "--config"])
            .arg(&rig_cfg)
            .arg("--write-config")
            .arg(&written)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("servo-tools rig starts");
        let mut lines = BufReader::new(child.stdout.take().expect("stdout")).lines();
        let mut next = || lines.next().and_then(Result::ok).unwrap_or_default();
        // The contract: the two path lines first; then the config line, written before them.
        let serial = next()
            .strip_prefix("serial: ")
            .expect("serial line")
            .to_string();
        let camera = next()
            .strip_prefix("camera: ")
            .expect("camera line")
            .to_string();
        let config = next();
        assert!(
            config.starts_with(&format!("config: {}", written.display())),
            "{config}"
        );
        let text = std::fs::read_to_string(&written).expect("the written config");
        let written: toml::Table = text.parse().expect("TOML");
        assert_eq!(written["camera"]["socket"].as_str(), Some(camera.as_str()));
        assert_eq!(written["serial"]["path"].as_str(), Some(serial.as_str()));
        Rig {
            child,
            serial,
            camera,
            written,
        }
    }

    /// The rig's exact value of a key measured at the arm (`section.key`).
    fn measured(&self, key: &str) -> Option<String> {
        ["serial", "control"]
            .iter()
            .find_map(|s| self.written[*s].get(key))
            .map(|v| v.to_string())
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        let pid = nix::unistd::Pid::from_raw(self.child.id() as i32);
        let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
        let _ = self.child.wait();
    }
}

/// The lab PC under a temporary directory.
struct Lab {
    dir: tempfile::TempDir,
}

impl Lab {
    fn root(&self) -> &Path {
        self.dir.path()
    }

    /// A README line or the template's text with the lab PC's directories moved here.
    fn map(&self, text: &str) -> String {
        let mut text = text.replace("sudo -u servo ", "");
        for d in LAB_DIRS {
            text = text.replace(d, &format!("{}{d}", self.root().display()));
        }
        text
    }

    fn config(&self) -> PathBuf {
        self.root().join("etc/servo/lab.toml")
    }
}

/// The template's line a key of the edit block replaces.
fn placeholder<'a>(template: &'a str, key: &str) -> &'a str {
    template
        .lines()
        .find(|l| l.starts_with(&format!("# {key} = ")))
        .unwrap_or_else(|| panic!("lab.toml leaves no `# {key} = …` line for the edit"))
}

/// The edit block applied: each key's placeholder line becomes the key, with the rig's
/// measured value where it has one.
fn edit(text: &str, block: &[String], rig: &Rig) -> String {
    let mut text = text.to_string();
    for line in block {
        let Some((key, value)) = line.split_once(" = ") else {
            assert!(line.starts_with('['), "edit line {line:?}");
            continue;
        };
        let value = rig.measured(key).unwrap_or_else(|| value.to_string());
        let old = placeholder(&text, key).to_string();
        text = text.replace(&old, &format!("{key} = {value}"));
    }
    text
}

/// The lab config pointed at the rig instead of the arm and the camera.
fn to_rig(text: &str, rig: &Rig) -> String {
    let lab_serial = lab_value(text, "path");
    let out = text
        .replace(
            "backend = \"v4l\"",
            &format!("backend = \"sim\"\nsocket = {:?}", rig.camera),
        )
        .replace(&lab_serial, &format!("{:?}", rig.serial))
        .replace("lock_memory = true", "lock_memory = false")
        .replace("fifo_priority = 40", "fifo_priority = 0")
        .replace("\ncpu = 1\n", "\n");
    assert!(out.contains("backend = \"sim\"") && out.contains(&rig.serial));
    out
}

/// The value text of the first `key = value` line.
fn lab_value(text: &str, key: &str) -> String {
    text.lines()
        .find_map(|l| l.strip_prefix(&format!("{key} = ")))
        .unwrap_or_else(|| panic!("lab.toml has {key}"))
        .trim()
        .to_string()
}

fn servo_print_config(config: &Path) -> std::process::Output {
    Command::new(bin_dir().join("servo"))
        .arg("--print-config")
        .arg("--config")
        .arg(config)
        .output()
        .expect("servo runs")
}

#[test]
fn the_deploy_walkthrough_runs_as_written_on_the_rig() {
    let readme = deploy_file("README.md");
    let template = deploy_file("lab.toml");
    let steps = steps(&readme);
    assert!(steps.len() >= 8, "{} marked steps", steps.len());
    let lab = Lab {
        dir: tempfile::tempdir().expect("temp dir"),
    };
    // The install step: /etc/servo with the template (not /run/servo, not /var/lib/servo:
    // the walkthrough must work before the service ever ran and without the latch's
    // directory made by hand).
    std::fs::create_dir_all(lab.root().join("etc/servo")).expect("etc");
    std::fs::create_dir_all(lab.root().join("tmp")).expect("tmp");
    let installed = lab.map(&template);
    std::fs::write(lab.config(), &installed).expect("install lab.toml");
    let rig = Rig::start(lab.root());
    let path = format!(
        "{}:{}",
        bin_dir().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut hardware = installed.clone();
    let mut on_rig = false;
    for step in &steps {
        if let Some(file) = &step.edit {
            assert_eq!(file, "/etc/servo/lab.toml");
            // The same edit with the lab's hardware keys: it loads as a real arm's config.
            hardware = edit(&hardware, &step.body, &rig);
            let hw = lab.root().join("hardware.toml");
            std::fs::write(&hw, &hardware).expect("hardware copy");
            let out = servo_print_config(&hw);
            assert_eq!(
                out.status.code(),
                Some(0),
                "the edited template: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let text = std::fs::read_to_string(lab.config()).expect("lab.toml");
            std::fs::write(lab.config(), edit(&text, &step.body, &rig)).expect("edit");
            continue;
        }
        for line in step.body.iter().filter(|l| !l.trim().is_empty()) {
            if !on_rig && !line.contains("--print-config") {
                // The first command that opens a device: the rig's instead of the lab's.
                let text = std::fs::read_to_string(lab.config()).expect("lab.toml");
                std::fs::write(lab.config(), to_rig(&text, &rig)).expect("to the rig");
                on_rig = true;
            }
            let command = lab.map(line);
            let mut child = Command::new("sh")
                .args(["-c", &command])
                .current_dir(lab.root())
                .env("PATH", &path)
                .env_remove("NOTIFY_SOCKET")
                .env_remove("INVOCATION_ID")
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .expect("sh");
            // The input is small (a few lines): it fits the pipe, and closing it is EOF.
            let mut stdin = child.stdin.take().expect("stdin");
            stdin.write_all(step.stdin.as_bytes()).expect("stdin");
            drop(stdin);
            let mut err = String::new();
            let mut stderr = child.stderr.take().expect("stderr");
            let reader = std::thread::spawn(move || {
                let _ = stderr.read_to_string(&mut err);
                err
            });
            let mut out = String::new();
            let _ = child
                .stdout
                .take()
                .expect("stdout")
                .read_to_string(&mut out);
            let status = child.wait().expect("wait");
            let err = reader.join().expect("stderr reader");
            let all = format!("{out}{err}");
            // Shown with `--nocapture`: the walkthrough's outputs, for its excerpts.
            eprintln!("$ {line}\n{all}");
            assert_eq!(
                status.code(),
                Some(step.exit),
                "`{line}` (as `{command}`):\n{all}"
            );
            for want in &step.expect {
                assert!(all.contains(want.as_str()), "`{line}`: {want:?} in\n{all}");
            }
        }
    }
    assert!(on_rig, "the walkthrough ran commands on the rig");
    // The first servo run outside the service made the latch's directory; the console's
    // directory, which only the unit makes, was left alone (the feed was off).
    assert!(lab.root().join("var/lib/servo").is_dir());
    assert!(!lab.root().join("run/servo").exists());
    assert!(
        lab.root().join("tmp/frame.png").is_file(),
        "camera grab wrote its frame"
    );
}

/// `Key=value` of the unit's lines.
fn unit_value<'a>(unit: &'a str, key: &str) -> &'a str {
    unit.lines()
        .find_map(|l| l.strip_prefix(&format!("{key}=")))
        .unwrap_or_else(|| panic!("servo.service has {key}="))
}

/// `systemd-escape --path --suffix=device`, for the characters a by-id name holds.
fn device_unit(path: &str) -> String {
    let mut out = String::new();
    for (i, part) in path.trim_start_matches('/').split('/').enumerate() {
        if i > 0 {
            out.push('-');
        }
        for c in part.chars() {
            if c.is_ascii_alphanumeric() || c == '_' || c == '.' {
                out.push(c);
            } else {
                out += &format!("\\x{:02x}", c as u32);
            }
        }
    }
    out + ".device"
}

#[test]
fn the_unit_the_template_and_the_walkthrough_agree() {
    let unit = deploy_file("servo.service");
    let lab = deploy_file("lab.toml");
    let readme = deploy_file("README.md");
    let exec = unit_value(&unit, "ExecStart");
    assert!(exec.contains("--config /etc/servo/lab.toml"), "{exec}");
    assert!(readme.contains("tools/deploy/lab.toml /etc/servo/lab.toml"));
    // Each directory the config and the unit's command line use is one the unit makes.
    let unquote = |v: String| v.trim_matches('"').to_string();
    let latch = unquote(lab_value(&lab, "fault_latch"));
    let socket = unquote(lab_value(&lab, "socket"));
    let dir_of = |p: &str| Path::new(p).parent().unwrap().display().to_string();
    assert_eq!(
        dir_of(&latch),
        format!("/var/lib/{}", unit_value(&unit, "StateDirectory"))
    );
    assert_eq!(
        dir_of(&socket),
        format!("/run/{}", unit_value(&unit, "RuntimeDirectory"))
    );
    let logs = format!("/var/log/{}/", unit_value(&unit, "LogsDirectory"));
    for flag in ["--telemetry ", "--transcript "] {
        let path = exec.split(flag).nth(1).expect(flag);
        assert!(path.starts_with(&logs), "{flag}{path}");
    }
    // The serial port by its stable name, and the unit waits for that device.
    let serial = unquote(lab_value(&lab, "path"));
    assert!(serial.starts_with("/dev/serial/by-id/"), "{serial}");
    let device = device_unit(&serial);
    assert_eq!(unit_value(&unit, "After"), device);
    assert_eq!(unit_value(&unit, "Wants"), device);
    assert!(!unit.contains("ttyUSB0\n") && !lab.contains("\"/dev/ttyUSB0\""));
    // The README's table of the values that differ from the defaults: the template's value
    // and the program's default, as the config loader has them.
    let default = servo::config::Config::default();
    let defaults: toml::Table = default.to_toml().expect("toml").parse().expect("toml");
    let cfg: toml::Table = lab.parse().expect("lab.toml is TOML");
    let mut rows = 0;
    for row in readme.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = row.split(" | ").collect();
        let key = cells[0].trim_start_matches("| `").trim_end_matches('`');
        let (section, name) = key.split_once('.').expect("section.key");
        let number = |s: &str| -> String {
            s.chars()
                .filter(|c| c.is_ascii_digit() || *c == '.')
                .collect()
        };
        let first = |v: &toml::Value| match v {
            toml::Value::Array(a) => a[0].to_string(),
            other => other.to_string().trim_matches('"').to_string(),
        };
        let shown = |cell: &str| {
            let n = number(cell);
            if n.is_empty() {
                cell.trim_matches('`').to_string()
            } else {
                n
            }
        };
        let value_of = |t: &toml::Table| first(&t[section][name]);
        let as_number = |s: String| s.parse::<f64>().map(|v| v.to_string()).unwrap_or(s);
        assert_eq!(
            as_number(value_of(&cfg)),
            as_number(shown(cells[1])),
            "{key}: lab.toml"
        );
        let default_cell = cells[2].split(" (").next().unwrap_or(cells[2]);
        assert_eq!(
            as_number(value_of(&defaults)),
            as_number(shown(default_cell)),
            "{key}: the default"
        );
        rows += 1;
    }
    assert!(rows >= 4, "{rows} rows");
}
