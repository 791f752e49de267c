//! What the binary prints about its run, parsed.
//!
//! Owns: [`ResultLine`], the result line of DESIGN.md §6 on stdout (its word and its
//! `key=value` fields), and [`LoopLine`], the loop's own accounting on stderr (frames,
//! allocations, dropped records, capture-to-write latency).
//! Never: judges a run (a missing or malformed field is reported naming it; whether a value is
//! right is for `checks` and the scenarios).
use std::collections::BTreeMap;

/// `result: converged iterations=N error_px=E frames=F`, `result: failed reason=WORD …` (a
/// fault) or `result: stopped reason=WORD …` (a clean stop: `signal`, `dry_run`, `operator`,
/// `max_frames`).
#[derive(Clone, Debug, PartialEq)]
pub struct ResultLine {
    /// `converged`, or the WORD of `reason=`.
    pub word: String,
    /// The line's form: `converged`, `stopped` or `failed`.
    pub form: String,
    pub fields: BTreeMap<String, String>,
}

impl ResultLine {
    pub fn parse(line: &str) -> Option<ResultLine> {
        let rest = line.strip_prefix("result: ")?;
        let mut parts = rest.split_whitespace();
        let head = parts.next()?;
        let fields: BTreeMap<String, String> = parts
            .filter_map(|p| p.split_once('='))
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        let word = match head {
            "converged" => "converged".to_string(),
            "stopped" | "failed" => fields.get("reason")?.clone(),
            _ => return None,
        };
        Some(ResultLine {
            word,
            form: head.to_string(),
            fields,
        })
    }

    pub fn converged(&self) -> bool {
        self.word == "converged"
    }

    /// A fault (`result: failed …`): anything else ended as asked.
    pub fn failed(&self) -> bool {
        self.form == "failed"
    }

    fn number<T: std::str::FromStr>(&self, key: &str) -> T {
        let v = self
            .fields
            .get(key)
            .unwrap_or_else(|| panic!("result line has no {key}=: {self:?}"));
        v.parse()
            .unwrap_or_else(|_| panic!("result line {key}={v} is not a number"))
    }

    pub fn iterations(&self) -> u32 {
        self.number("iterations")
    }
    pub fn error_px(&self) -> f32 {
        self.number("error_px")
    }
    pub fn frames(&self) -> u32 {
        self.number("frames")
    }
}

/// `loop: frames=F allocations=A dropped_records=D latency_samples=N latency_p50_us=X
/// latency_p99_us=Y latency_max_us=Z bad_frames=B seq_gaps=G frames_dropped=M`, the last
/// thing the firmware prints on stderr.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopLine {
    pub frames: u64,
    /// Heap allocations on the loop thread during the loop (invariant 6).
    pub allocations: u64,
    /// Telemetry records the logger's queue could not take.
    pub dropped_records: u64,
    /// Capture-to-write latency over the frames that wrote a batch.
    pub latency: Latency,
    /// Bad frames the firmware skipped, sequence gaps and frames missing in them.
    pub bad_frames: u64,
    pub seq_gaps: u64,
    pub frames_dropped: u64,
}

/// The `latency_*` fields of the [`LoopLine`] (µs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Latency {
    /// Frames that wrote a batch (the only ones timed).
    pub samples: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

impl LoopLine {
    /// The first `loop:` line of `stderr`; the error names what is missing or malformed.
    pub fn find(stderr: &str) -> Result<LoopLine, String> {
        let line = stderr
            .lines()
            .find(|l| l.starts_with("loop: "))
            .ok_or("no `loop:` line on stderr")?;
        LoopLine::parse(line)
    }

    pub fn parse(line: &str) -> Result<LoopLine, String> {
        let rest = line
            .strip_prefix("loop: ")
            .ok_or_else(|| format!("not a `loop:` line: {line:?}"))?;
        let fields: BTreeMap<&str, &str> = rest
            .split_whitespace()
            .filter_map(|p| p.split_once('='))
            .collect();
        fn field<T: std::str::FromStr>(
            fields: &BTreeMap<&str, &str>,
            key: &str,
            line: &str,
        ) -> Result<T, String> {
            let v = fields
                .get(key)
                .ok_or_else(|| format!("`loop:` line without {key}=: {line:?}"))?;
            v.parse()
                .map_err(|_| format!("`loop:` line: {key}={v} is not a number"))
        }
        Ok(LoopLine {
            frames: field(&fields, "frames", line)?,
            allocations: field(&fields, "allocations", line)?,
            dropped_records: field(&fields, "dropped_records", line)?,
            latency: Latency {
                samples: field(&fields, "latency_samples", line)?,
                p50_us: field(&fields, "latency_p50_us", line)?,
                p99_us: field(&fields, "latency_p99_us", line)?,
                max_us: field(&fields, "latency_max_us", line)?,
            },
            bad_frames: field(&fields, "bad_frames", line)?,
            seq_gaps: field(&fields, "seq_gaps", line)?,
            frames_dropped: field(&fields, "frames_dropped", line)?,
        })
    }
}

impl Latency {
    /// Every value finite and not negative, and p50 ≤ p99 ≤ max: what any summary of a
    /// histogram must be (no bound on the values: they are wall time).
    pub fn well_formed(&self) -> bool {
        let v = [self.p50_us, self.p99_us, self.max_us];
        v.iter().all(|x| x.is_finite() && *x >= 0.0)
            && self.p50_us <= self.p99_us
            && self.p99_us <= self.max_us
    }

    /// [`Latency::well_formed`] with something measured: every value above zero.
    pub fn measured(&self) -> bool {
        self.well_formed() && self.p50_us > 0.0
    }
}

impl std::fmt::Display for Latency {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "latency samples={} p50={} µs p99={} µs max={} µs",
            self.samples, self.p50_us, self.p99_us, self.max_us
        )
    }
}
