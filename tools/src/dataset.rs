//! The babbling data file: its CSV schema, a validating reader (records from the `csv`
//! crate, every field checked here), a writer, and the split.
//!
//! Owns: the column names and units (the header row), the two kinds of rows (`approach`:
//! one joint perturbation around a pose; `plane`: one joint-1 sample with the object held at
//! the tool point, and optionally the effector seen alone at the same pose: `u_g_px`,
//! `v_g_px`, `area_g_px2` all three or none), the rules saying which fields a kind of row needs, the row formatting
//! used by `collect`, and the equal-spacing split into training / validation / test sets.
//! Never: trains, normalises or guesses. A malformed file is an error naming the file, the
//! line and the column; nothing in a file can make it panic.
//!
//! Format: UTF-8 text, `,` separated, no quoting. Lines starting with `#` are comments
//! (collect writes its settings there). The first other line is the header, exactly
//! [`COLUMNS`] in order. Each further line is one sample; a field that does not apply to the
//! row's kind is empty, every other field is a finite decimal number.

use std::fmt;
use std::path::{Path, PathBuf};

/// One column of the data file: its header name and what it holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Column {
    pub name: &'static str,
    /// Which kinds of row carry a value in this column.
    pub needed_by: Need,
}

/// Which kinds of rows carry a value in a column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Need {
    Both,
    ApproachOnly,
    PlaneOnly,
    /// Required in approach rows; in plane rows the effector pass's sighting (the three
    /// such columns all given, or all empty).
    ApproachAndPlaneEffector,
}

/// Index of each column in [`COLUMNS`].
pub mod col {
    pub const KIND: usize = 0;
    pub const ZONE: usize = 1;
    pub const THETA1: usize = 2;
    pub const THETA2: usize = 3;
    pub const THETA3: usize = 4;
    pub const THETA4: usize = 5;
    pub const U_G: usize = 6;
    pub const V_G: usize = 7;
    pub const DU: usize = 8;
    pub const DV: usize = 9;
    pub const DTHETA2: usize = 10;
    pub const DTHETA3: usize = 11;
    pub const DTHETA4: usize = 12;
    pub const AREA_G: usize = 13;
    pub const U_OBJ: usize = 14;
    pub const V_OBJ: usize = 15;
    pub const AREA_OBJ: usize = 16;
    pub const AREA_MARK: usize = 17;
    pub const AREA_RATIO: usize = 18;
}

/// The header row, in order. Units: `_deg` degrees (controller convention), `_px` pixels,
/// `_px2` pixel counts; `area_ratio` = area_obj / area_mark.
pub const COLUMNS: [Column; 19] = [
    Column {
        name: "kind",
        needed_by: Need::Both,
    },
    Column {
        name: "zone",
        needed_by: Need::Both,
    },
    Column {
        name: "theta1_deg",
        needed_by: Need::Both,
    },
    Column {
        name: "theta2_deg",
        needed_by: Need::Both,
    },
    Column {
        name: "theta3_deg",
        needed_by: Need::Both,
    },
    Column {
        name: "theta4_deg",
        needed_by: Need::Both,
    },
    Column {
        name: "u_g_px",
        needed_by: Need::ApproachAndPlaneEffector,
    },
    Column {
        name: "v_g_px",
        needed_by: Need::ApproachAndPlaneEffector,
    },
    Column {
        name: "du_px",
        needed_by: Need::ApproachOnly,
    },
    Column {
        name: "dv_px",
        needed_by: Need::ApproachOnly,
    },
    Column {
        name: "dtheta2_deg",
        needed_by: Need::ApproachOnly,
    },
    Column {
        name: "dtheta3_deg",
        needed_by: Need::ApproachOnly,
    },
    Column {
        name: "dtheta4_deg",
        needed_by: Need::ApproachOnly,
    },
    Column {
        name: "area_g_px2",
        needed_by: Need::ApproachAndPlaneEffector,
    },
    Column {
        name: "u_obj_px",
        needed_by: Need::PlaneOnly,
    },
    Column {
        name: "v_obj_px",
        needed_by: Need::PlaneOnly,
    },
    Column {
        name: "area_obj_px2",
        needed_by: Need::PlaneOnly,
    },
    Column {
        name: "area_mark_px2",
        needed_by: Need::Both,
    },
    Column {
        name: "area_ratio",
        needed_by: Need::PlaneOnly,
    },
];

/// The header line (no line terminator).
pub fn header_line() -> String {
    COLUMNS.iter().map(|c| c.name).collect::<Vec<_>>().join(",")
}

/// One joint perturbation around a pose (thesis protocol): where the effector was in the
/// image, how far it moved, and which joint increments moved it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ApproachSample {
    /// 1, 2 or 3 (thesis Fig. 5.5).
    pub zone: u8,
    /// Pose before the perturbation: W, S, E, P (degrees).
    pub pose: [f64; 4],
    /// Effector image position before the perturbation.
    pub u_g: f64,
    pub v_g: f64,
    /// Image displacement of the effector caused by the perturbation.
    pub du: f64,
    pub dv: f64,
    /// Joint increments of joints 2, 3, 4 (degrees).
    pub dtheta: [f64; 3],
    /// Effector blob area before the perturbation.
    pub area_g: f64,
    /// Fixed mark blob area before the perturbation.
    pub area_mark: f64,
}

/// One joint-1 sample: the object held at the tool point, seen with the fixed mark.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneSample {
    pub zone: u8,
    /// Pose: W (= θ1, the net's output), S, E, P (degrees).
    pub pose: [f64; 4],
    pub u_obj: f64,
    pub v_obj: f64,
    pub area_obj: f64,
    pub area_mark: f64,
    /// area_obj / area_mark.
    pub area_ratio: f64,
    /// The effector seen at the same pose without the object (the sweep's effector pass):
    /// where the effector is, and how large, when the tool point is at the object's centre.
    pub effector: Option<EffectorSighting>,
}

/// The first words of the line that marks a data file `collect` has not finished (a
/// checkpoint of a stopped run): [`parse`] refuses such a file.
pub const INCOMPLETE_MARK: &str = "# incomplete:";

/// The effector's blob in the sweep's effector pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EffectorSighting {
    pub u_g: f64,
    pub v_g: f64,
    pub area_g: f64,
}

/// A row of the data file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sample {
    Approach(ApproachSample),
    Plane(PlaneSample),
}

/// A whole data file, rows in file order, with their line numbers.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dataset {
    pub approach: Vec<(usize, ApproachSample)>,
    pub plane: Vec<(usize, PlaneSample)>,
}

impl Dataset {
    /// Approach samples of one zone (1..=3), in file order.
    pub fn approach_in_zone(&self, zone: u8) -> Vec<ApproachSample> {
        self.approach
            .iter()
            .filter(|(_, s)| s.zone == zone)
            .map(|(_, s)| *s)
            .collect()
    }
}

/// What is wrong with a data file, and where.
#[derive(Clone, Debug, PartialEq)]
pub struct DataError {
    pub path: PathBuf,
    /// 1-based line number, when the problem is on one line.
    pub line: Option<usize>,
    /// 1-based column number and its header name, when the problem is in one field.
    pub column: Option<(usize, &'static str)>,
    pub message: String,
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some(line) = self.line {
            write!(f, ": line {line}")?;
        }
        if let Some((n, name)) = self.column {
            write!(f, ", column {n} ({name})")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for DataError {}

/// Parses and validates the bytes of a data file (`path` only names it in errors).
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Dataset, DataError> {
    let err = |line: Option<usize>, column: Option<usize>, message: String| DataError {
        path: path.to_path_buf(),
        line,
        column: column.map(|c| (c + 1, COLUMNS[c].name)),
        message,
    };
    let text = match std::str::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            let line = bytes[..e.valid_up_to()]
                .iter()
                .filter(|&&b| b == b'\n')
                .count()
                + 1;
            return Err(err(Some(line), None, "not UTF-8 text".into()));
        }
    };
    if text.is_empty() {
        return Err(err(None, None, "empty file (no header row)".into()));
    }
    if let Some((_, n)) = text
        .lines()
        .zip(1..)
        .find(|(l, _)| l.starts_with(INCOMPLETE_MARK))
    {
        return Err(err(
            Some(n),
            None,
            "incomplete: `servo-tools collect` stopped before the end of its plan; finish it \
             with `servo-tools collect --resume` (same --config and --out)"
                .into(),
        ));
    }
    let mut reader = csv::ReaderBuilder::new()
        // The header is checked below, naming the column that is wrong.
        .has_headers(false)
        // So are the field counts (csv would only say "found n fields").
        .flexible(true)
        // The format has no quoting: a quote is an ordinary byte (and so not a number).
        .quoting(false)
        .comment(Some(b'#'))
        // Lines end at LF; the CR of a CR LF is trimmed with the other blanks. (csv's default
        // would also end a record at a lone CR, splitting a line in two.)
        .terminator(csv::Terminator::Any(b'\n'))
        .trim(csv::Trim::All)
        .from_reader(bytes);
    // csv skips blank lines without a word, and this format refuses them: the lines between
    // two records are looked at here, and may only be comments.
    let mut lines = text.lines().zip(1..).peekable();
    // Returns the text of line `up_to` itself.
    let mut skipped = |up_to: usize| -> Result<Option<&str>, DataError> {
        let mut this = None;
        while let Some((line, n)) = lines.next_if(|&(_, n)| n <= up_to) {
            if n == up_to {
                this = Some(line);
            } else if !line.starts_with('#') {
                return Err(err(Some(n), None, "empty line".into()));
            }
        }
        Ok(this)
    };
    let mut data = Dataset::default();
    let mut header_seen = false;
    let mut record = csv::StringRecord::new();
    loop {
        match reader.read_record(&mut record) {
            Ok(true) => {}
            Ok(false) => break,
            // Reading from memory, after the UTF-8 check, with `flexible`: not expected.
            Err(e) => return Err(err(None, None, format!("unreadable: {e}"))),
        }
        let line_no = record_line(bytes, reader.position());
        // csv reads a comment that ends the file without a terminator as one empty record.
        if skipped(line_no)?.is_some_and(|l| l.starts_with('#')) {
            continue;
        }
        let fields: Vec<&str> = record.iter().collect();
        if !header_seen {
            check_header(&fields).map_err(|(c, m)| err(Some(line_no), c, m))?;
            header_seen = true;
            continue;
        }
        let sample = parse_row(&fields).map_err(|(c, m)| err(Some(line_no), c, m))?;
        match sample {
            Sample::Approach(s) => data.approach.push((line_no, s)),
            Sample::Plane(s) => data.plane.push((line_no, s)),
        }
    }
    skipped(usize::MAX)?;
    if !header_seen {
        return Err(err(None, None, "no header row (only comments)".into()));
    }
    if data.approach.is_empty() && data.plane.is_empty() {
        return Err(err(None, None, "no data rows after the header".into()));
    }
    Ok(data)
}

/// The 1-based line of the record that ended at `end`. csv's `Position` of a record is where
/// its scan began, before the comment and blank lines it skipped; a record here is one line,
/// ended by its LF (then `end` is on the next line) or by the end of the file.
fn record_line(bytes: &[u8], end: &csv::Position) -> usize {
    let end_byte = usize::try_from(end.byte()).map_or(bytes.len(), |b| b.min(bytes.len()));
    let line = usize::try_from(end.line()).unwrap_or(usize::MAX);
    if bytes[..end_byte].ends_with(b"\n") {
        line.saturating_sub(1)
    } else {
        line
    }
}

fn check_header(fields: &[&str]) -> Result<(), (Option<usize>, String)> {
    for (i, c) in COLUMNS.iter().enumerate() {
        match fields.get(i) {
            Some(&f) if f == c.name => {}
            Some(f) => {
                return Err((
                    Some(i),
                    format!("header names `{f}`, expected `{}`", c.name),
                ))
            }
            None => {
                return Err((
                    Some(i),
                    format!(
                        "header has {} columns, expected {} (missing `{}`)",
                        fields.len(),
                        COLUMNS.len(),
                        c.name
                    ),
                ))
            }
        }
    }
    if fields.len() > COLUMNS.len() {
        return Err((
            None,
            format!(
                "header has {} columns, expected {} (extra column {}: `{}`)",
                fields.len(),
                COLUMNS.len(),
                COLUMNS.len() + 1,
                fields[COLUMNS.len()]
            ),
        ));
    }
    Ok(())
}

type RowError = (Option<usize>, String);

/// One data record, its fields trimmed.
fn parse_row(fields: &[&str]) -> Result<Sample, RowError> {
    // A line of only blanks (csv itself skips the empty ones).
    if fields == [""] {
        return Err((None, "empty line".into()));
    }
    if fields.len() != COLUMNS.len() {
        let column = fields.len().min(COLUMNS.len() - 1);
        return Err((
            if fields.len() < COLUMNS.len() {
                Some(column)
            } else {
                None
            },
            format!(
                "{} fields, expected {} (one per header column)",
                fields.len(),
                COLUMNS.len()
            ),
        ));
    }
    let approach = match fields[col::KIND] {
        "approach" => true,
        "plane" => false,
        other => {
            return Err((
                Some(col::KIND),
                format!("unknown kind `{other}`, expected `approach` or `plane`"),
            ))
        }
    };
    let kind_name = if approach { "approach" } else { "plane" };
    let mut values = [0.0f64; 19];
    // A plane row's effector sighting: all three columns or none.
    let effector_cols = [col::U_G, col::V_G, col::AREA_G];
    let plane_effector = !approach && effector_cols.iter().any(|&i| !fields[i].is_empty());
    if plane_effector {
        if let Some(&i) = effector_cols.iter().find(|&&i| fields[i].is_empty()) {
            return Err((
                Some(i),
                "missing value: in `plane` rows u_g_px, v_g_px and area_g_px2 go together                  (the effector pass), all three or none"
                    .into(),
            ));
        }
    }
    for (i, c) in COLUMNS.iter().enumerate().skip(1) {
        let needed = match c.needed_by {
            Need::Both => true,
            Need::ApproachOnly => approach,
            Need::PlaneOnly => !approach,
            Need::ApproachAndPlaneEffector => approach || plane_effector,
        };
        let f = fields[i];
        if !needed {
            if !f.is_empty() {
                return Err((
                    Some(i),
                    format!("must be empty in `{kind_name}` rows, found `{f}`"),
                ));
            }
            continue;
        }
        if f.is_empty() {
            return Err((
                Some(i),
                format!("missing value (required in `{kind_name}` rows)"),
            ));
        }
        let v: f64 = f
            .parse()
            .map_err(|_| (Some(i), format!("not a number: `{f}`")))?;
        if !v.is_finite() {
            return Err((Some(i), format!("not a finite number: `{f}`")));
        }
        values[i] = v;
    }
    let z = values[col::ZONE];
    let zone = if z == 1.0 || z == 2.0 || z == 3.0 {
        z as u8
    } else {
        return Err((
            Some(col::ZONE),
            format!("zone must be 1, 2 or 3, found `{}`", fields[col::ZONE]),
        ));
    };
    let positive = |i: usize| -> Result<f64, RowError> {
        if values[i] > 0.0 {
            Ok(values[i])
        } else {
            Err((Some(i), format!("must be > 0, found `{}`", fields[i])))
        }
    };
    let pose = [
        values[col::THETA1],
        values[col::THETA2],
        values[col::THETA3],
        values[col::THETA4],
    ];
    if approach {
        Ok(Sample::Approach(ApproachSample {
            zone,
            pose,
            u_g: values[col::U_G],
            v_g: values[col::V_G],
            du: values[col::DU],
            dv: values[col::DV],
            dtheta: [
                values[col::DTHETA2],
                values[col::DTHETA3],
                values[col::DTHETA4],
            ],
            area_g: positive(col::AREA_G)?,
            area_mark: positive(col::AREA_MARK)?,
        }))
    } else {
        Ok(Sample::Plane(PlaneSample {
            zone,
            pose,
            u_obj: values[col::U_OBJ],
            v_obj: values[col::V_OBJ],
            area_obj: positive(col::AREA_OBJ)?,
            area_mark: positive(col::AREA_MARK)?,
            area_ratio: positive(col::AREA_RATIO)?,
            effector: if plane_effector {
                Some(EffectorSighting {
                    u_g: values[col::U_G],
                    v_g: values[col::V_G],
                    area_g: positive(col::AREA_G)?,
                })
            } else {
                None
            },
        }))
    }
}

/// Formats one sample as a data line (no terminator). Angles with 2 decimals (what the
/// command language carries), image quantities with 3, the ratio with 6.
/// (Written by hand rather than with `csv::Writer`: the fields are numbers and two fixed
/// words, which never need quoting, and `collect` writes the comment lines and the header
/// around these lines itself, which `csv::Writer` has no notion of.)
pub fn format_row(s: &Sample) -> String {
    let mut f: Vec<String> = vec![String::new(); COLUMNS.len()];
    let deg = |v: f64| format!("{v:.2}");
    let px = |v: f64| format!("{v:.3}");
    let (zone, pose, mark) = match s {
        Sample::Approach(a) => (a.zone, a.pose, a.area_mark),
        Sample::Plane(p) => (p.zone, p.pose, p.area_mark),
    };
    f[col::ZONE] = zone.to_string();
    for (j, v) in pose.iter().enumerate() {
        f[col::THETA1 + j] = deg(*v);
    }
    f[col::AREA_MARK] = px(mark);
    match s {
        Sample::Approach(a) => {
            f[col::KIND] = "approach".into();
            f[col::U_G] = px(a.u_g);
            f[col::V_G] = px(a.v_g);
            f[col::DU] = px(a.du);
            f[col::DV] = px(a.dv);
            for (j, v) in a.dtheta.iter().enumerate() {
                f[col::DTHETA2 + j] = deg(*v);
            }
            f[col::AREA_G] = px(a.area_g);
        }
        Sample::Plane(p) => {
            f[col::KIND] = "plane".into();
            f[col::U_OBJ] = px(p.u_obj);
            f[col::V_OBJ] = px(p.v_obj);
            f[col::AREA_OBJ] = px(p.area_obj);
            f[col::AREA_RATIO] = format!("{:.6}", p.area_ratio);
            if let Some(g) = p.effector {
                f[col::U_G] = px(g.u_g);
                f[col::V_G] = px(g.v_g);
                f[col::AREA_G] = px(g.area_g);
            }
        }
    }
    f.join(",")
}

/// Which samples form the test set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TestSet {
    /// The quarter never used for training or validation.
    Unseen,
    /// The thesis's composition: the unseen quarter plus one quarter of the training data.
    Thesis,
}

/// Indices of a subset of samples, split by equal spacing (MATLAB's `1:4:end`, …).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Split {
    pub train: Vec<usize>,
    pub validation: Vec<usize>,
    pub test: Vec<usize>,
}

/// Equal-spacing split of `n` samples, as in the NN Toolbox examples the thesis follows:
/// with 1-based index k, training = k ≡ 1, 3 (mod 4), test = k ≡ 2, validation = k ≡ 0.
/// With [`TestSet::Thesis`], the test set also holds the training samples with k ≡ 1.
pub fn split(n: usize, test_set: TestSet) -> Split {
    let mut s = Split {
        train: Vec::new(),
        validation: Vec::new(),
        test: Vec::new(),
    };
    for i in 0..n {
        match i % 4 {
            0 | 2 => s.train.push(i),
            1 => s.test.push(i),
            _ => s.validation.push(i),
        }
    }
    if test_set == TestSet::Thesis {
        s.test = (0..n).filter(|i| i % 4 == 0 || i % 4 == 1).collect();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn approach_row() -> String {
        "approach,2,0.00,30.00,90.00,0.00,320.5,200.25,-3.5,4.0,1.25,-0.5,2.00,310,,,,2800,"
            .to_string()
    }

    fn plane_row() -> String {
        "plane,1,-12.00,30.00,90.00,0.00,,,,,,,,,300.5,180.0,4100,2800,1.464286".to_string()
    }

    fn file(rows: &[String]) -> Vec<u8> {
        let mut s = format!("# comment\n{}\n", header_line());
        for r in rows {
            s.push_str(r);
            s.push('\n');
        }
        s.into_bytes()
    }

    fn parse_err(bytes: &[u8]) -> DataError {
        match parse(Path::new("d.csv"), bytes) {
            Err(e) => e,
            Ok(d) => panic!("accepted bad data: {d:?}"),
        }
    }

    #[test]
    fn reads_both_kinds_with_line_numbers() {
        let d = parse(Path::new("d.csv"), &file(&[approach_row(), plane_row()])).unwrap();
        assert_eq!(d.approach.len(), 1);
        assert_eq!(d.approach[0].0, 3);
        let a = d.approach[0].1;
        assert_eq!(a.zone, 2);
        assert_eq!(a.pose, [0.0, 30.0, 90.0, 0.0]);
        assert_eq!((a.u_g, a.v_g, a.du, a.dv), (320.5, 200.25, -3.5, 4.0));
        assert_eq!(a.dtheta, [1.25, -0.5, 2.0]);
        assert_eq!(d.plane.len(), 1);
        assert_eq!(d.plane[0].0, 4);
        assert_eq!(d.plane[0].1.area_ratio, 1.464286);
    }

    #[test]
    fn format_then_parse_round_trips() {
        let d = parse(Path::new("d.csv"), &file(&[approach_row(), plane_row()])).unwrap();
        let rows = [
            format_row(&Sample::Approach(d.approach[0].1)),
            format_row(&Sample::Plane(d.plane[0].1)),
        ];
        let again = parse(Path::new("d.csv"), &file(&rows)).unwrap();
        assert_eq!(again, d);
    }

    #[test]
    fn crlf_lines_are_accepted() {
        let bytes = String::from_utf8(file(&[approach_row()]))
            .unwrap()
            .replace('\n', "\r\n");
        let d = parse(Path::new("d.csv"), bytes.as_bytes()).unwrap();
        assert_eq!(d.approach.len(), 1);
    }

    #[test]
    fn errors_name_line_and_column() {
        let bad = approach_row().replace("320.5", "abc");
        let e = parse_err(&file(&[approach_row(), bad]));
        assert_eq!(e.line, Some(4));
        assert_eq!(e.column, Some((7, "u_g_px")));
        assert!(e
            .to_string()
            .starts_with("d.csv: line 4, column 7 (u_g_px): not a number"));
    }

    #[test]
    fn non_finite_is_refused() {
        for v in ["NaN", "inf", "-infinity"] {
            let e = parse_err(&file(&[approach_row().replace("-3.5", v)]));
            assert_eq!(e.column, Some((9, "du_px")), "{v}");
            assert!(e.message.contains("finite"), "{v}: {e}");
        }
    }

    #[test]
    fn wrong_field_count_is_refused() {
        let e = parse_err(&file(&[format!("{},1", approach_row())]));
        assert_eq!(e.line, Some(3));
        assert!(e.message.contains("20 fields, expected 19"), "{e}");
        let short: String = approach_row().rsplitn(3, ',').nth(2).unwrap().to_string();
        let e = parse_err(&file(&[short]));
        assert_eq!(e.column, Some((18, "area_mark_px2")));
    }

    #[test]
    fn empty_and_header_problems() {
        assert!(parse_err(b"").message.contains("empty file"));
        assert!(parse_err(b"# only\n").message.contains("no header"));
        let e = parse_err(format!("{}\n", header_line()).as_bytes());
        assert!(e.message.contains("no data rows"));
        let e = parse_err(b"kind,zone\n");
        assert_eq!(e.column, Some((3, "theta1_deg")));
        let e = parse_err(header_line().replace("du_px", "dx").as_bytes());
        assert_eq!(e.line, Some(1));
        assert_eq!(e.column, Some((9, "du_px")));
    }

    #[test]
    fn kind_rules_are_enforced() {
        let e = parse_err(&file(&[approach_row().replacen("approach", "other", 1)]));
        assert_eq!(e.column, Some((1, "kind")));
        let e = parse_err(&file(&[plane_row().replace(",,,,,,,,,", ",,,1,,,,,,")]));
        assert_eq!(e.column, Some((9, "du_px")));
        assert!(e.message.contains("must be empty"));
        // The effector pass's three columns go together in plane rows.
        let e = parse_err(&file(&[plane_row().replace(",,,,,,,,,", ",1,,,,,,,,")]));
        assert_eq!(e.column, Some((8, "v_g_px")));
        assert!(e.message.contains("go together"), "{}", e.message);
        let row = plane_row().replace(",,,,,,,,,", ",301.5,181.0,,,,,,210,");
        let d = parse(Path::new("d.csv"), &file(&[row])).unwrap();
        let g = d.plane[0].1.effector.unwrap();
        assert_eq!((g.u_g, g.v_g, g.area_g), (301.5, 181.0, 210.0));
        let back = format_row(&Sample::Plane(d.plane[0].1));
        assert_eq!(
            back,
            "plane,1,-12.00,30.00,90.00,0.00,301.500,181.000,,,,,,210.000,300.500,180.000,\
             4100.000,2800.000,1.464286"
        );
        let e = parse_err(&file(&[approach_row().replace(",320.5,", ",,")]));
        assert!(e.message.contains("missing value"));
        let e = parse_err(&file(&[approach_row().replacen(",2,", ",4,", 1)]));
        assert_eq!(e.column, Some((2, "zone")));
        let e = parse_err(&file(&[approach_row().replace(",310,", ",0,")]));
        assert_eq!(e.column, Some((14, "area_g_px2")));
        let e = parse_err(&file(&[approach_row(), String::new(), approach_row()]));
        assert_eq!(e.line, Some(4));
        assert!(e.message.contains("empty line"));
    }

    #[test]
    fn line_numbers_count_comments_and_line_ends() {
        // Comments between rows, CR LF, and a last row without a terminator.
        let text = format!(
            "# a\r\n# b\r\n{}\r\n{}\r\n# mid\r\n#\r\n{}\r\n# end, unterminated",
            header_line(),
            approach_row(),
            plane_row()
        );
        let d = parse(Path::new("d.csv"), text.as_bytes()).unwrap();
        assert_eq!((d.approach[0].0, d.plane[0].0), (4, 7));
        let text = format!("{}\n# mid\n{}", header_line(), approach_row());
        let d = parse(Path::new("d.csv"), text.as_bytes()).unwrap();
        assert_eq!(d.approach[0].0, 3);
        let bad = format!(
            "{}\n# mid\n{}",
            header_line(),
            approach_row().replace("310", "x")
        );
        let e = parse_err(bad.as_bytes());
        assert_eq!((e.line, e.column), (Some(3), Some((14, "area_g_px2"))));
    }

    #[test]
    fn blank_lines_are_refused_wherever_they_are() {
        for (rows, line) in [
            (vec![String::new(), approach_row()], 3),
            (vec![approach_row(), "  \t".into()], 4),
            (vec![approach_row(), String::new()], 4),
            (
                vec![approach_row(), "# c".into(), "\r".into(), approach_row()],
                5,
            ),
        ] {
            let e = parse_err(&file(&rows));
            assert_eq!(e.line, Some(line), "{rows:?}: {e}");
            assert_eq!(e.message, "empty line", "{rows:?}");
        }
        let e = parse_err(format!("\n{}\n{}\n", header_line(), approach_row()).as_bytes());
        assert_eq!((e.line, e.message.as_str()), (Some(1), "empty line"));
    }

    #[test]
    fn quotes_and_lone_carriage_returns_are_not_syntax() {
        let e = parse_err(&file(&[approach_row().replace("320.5", "\"320.5\"")]));
        assert_eq!(e.column, Some((7, "u_g_px")));
        assert!(e.message.contains("not a number"), "{e}");
        // A CR inside a line does not end it (csv's default terminator would split the row).
        let e = parse_err(&file(&[approach_row().replace(",2800,", ",2800,\r#")]));
        assert_eq!((e.line, e.column), (Some(3), Some((19, "area_ratio"))));
        assert!(e.message.contains("must be empty"), "{e}");
    }

    #[test]
    fn split_is_equally_spaced_and_disjoint() {
        let s = split(10, TestSet::Unseen);
        assert_eq!(s.train, vec![0, 2, 4, 6, 8]);
        assert_eq!(s.test, vec![1, 5, 9]);
        assert_eq!(s.validation, vec![3, 7]);
        let t = split(10, TestSet::Thesis);
        assert_eq!(t.train, s.train);
        assert_eq!(t.test, vec![0, 1, 4, 5, 8, 9]);
    }
}
