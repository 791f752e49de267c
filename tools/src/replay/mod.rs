//! `servo-tools replay DIR|FILE`: a recording of `servo --record DIR` run again through the core.
//!
//! Owns: the command (identity check: every byte the core writes must equal the recorded
//! bytes, from the recorded frames when there are any, else from the recorded features; exit
//! 0 identical, 1 divergence, 2 bad input), the model check (a recording made with another
//! model replays only with `--model` pointing at it), and the what-if (`--model FILE` /
//! `--controller NAME`: the same inputs through another model or controller, side by side,
//! no identity check — see [`whatif`]). `--png` draws the trajectory as `servo-tools sim`.
//! Never: moves anything; takes an input from anywhere but the recording.
pub mod model_file;
pub mod whatif;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::rc::Rc;

use servo::record::replay::{build_controller, recorded_config, replay, Replayed};
use servo::record::Recording;
use servo_models::ServoModel;

use crate::controllers::ControllerName;

#[derive(clap::Args)]
pub struct Args {
    /// The recording: the directory of `servo --record DIR`, or its `run.srec` file.
    #[arg(value_name = "DIR|FILE")]
    pub dir: PathBuf,
    /// What-if: replay the same inputs through this model (a `default_model.rs` written by
    /// `servo-tools train`); also the way to replay a recording made with another model.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// What-if: replay the same inputs through this approach controller.
    #[arg(long, value_enum, value_name = "NAME")]
    pub controller: Option<ControllerName>,
    /// Replay from the recorded features even when frames were recorded.
    #[arg(long)]
    pub features: bool,
    /// Draw the replayed trajectory (as `servo-tools sim --png`).
    #[arg(long, value_name = "FILE")]
    pub png: Option<PathBuf>,
    /// The nets of `--controller learned|hybrid` (trained at start-up, as `sim`).
    #[command(flatten)]
    pub learned: crate::learned_nets::LearnedArgs,
}

/// The recording at `path`: a directory of `servo --record DIR`, or the `run.srec` in it
/// (anything but a directory is read as the file, which refuses what is not a recording).
pub fn read(path: &Path) -> Result<Recording, servo::record::RecordError> {
    if path.is_dir() {
        servo::record::read_dir(path)
    } else {
        servo::record::read_file(path)
    }
}

const EXIT_DIVERGED: u8 = 1;
const EXIT_BAD_INPUT: u8 = 2;

/// The model the run needs: the compiled-in one if the hashes agree, else `--model`'s.
fn model_for(rec: &Recording, args: &Args) -> Result<ServoModel, String> {
    let compiled = servo::record::model_sha256(&servo_models::DEFAULT);
    match &args.model {
        Some(path) => model_file::load(path),
        None if compiled == rec.header.model_sha256 => Ok(servo_models::DEFAULT),
        None => Err(format!(
            "{} was recorded with the model sha256 {}, this build has {} compiled in: \
             replay it with --model FILE pointing at that model (a default_model.rs written \
             by servo-tools train)",
            rec.file.display(),
            rec.header.model_sha256,
            compiled
        )),
    }
}

pub fn run(args: Args) -> ExitCode {
    let bad = |e: String| {
        eprintln!("servo-tools replay: {e}");
        ExitCode::from(EXIT_BAD_INPUT)
    };
    let rec = match read(&args.dir) {
        Ok(r) => Rc::new(r),
        Err(e) => return bad(e.to_string()),
    };
    let cfg = match recorded_config(&rec) {
        Ok(c) => c,
        Err(e) => return bad(e),
    };
    let model = match model_for(&rec, &args) {
        Ok(m) => m,
        Err(e) => return bad(e),
    };
    let hash = servo::record::model_sha256(&model);
    let what_if = args.controller.is_some() || hash != rec.header.model_sha256;
    if what_if {
        return whatif::run(&rec, &cfg, &model, &args);
    }
    let controller = match build_controller(&cfg, &rec, &model) {
        Ok(c) => c,
        Err(e) => return bad(e),
    };
    let use_frames = rec.header.frames && !args.features;
    let replayed = match replay(&rec, &cfg, controller, true, use_frames) {
        Ok(r) => r,
        Err(e) => return bad(e),
    };
    print_summary(&rec, &replayed, use_frames);
    if let Some(png) = &args.png {
        if let Err(e) = whatif::draw(png, &rec, &cfg, &replayed, "replay") {
            return bad(e);
        }
    }
    match &replayed.divergence {
        Some(d) => {
            println!("replay: DIVERGED at {d}");
            ExitCode::from(EXIT_DIVERGED)
        }
        None => ExitCode::SUCCESS,
    }
}

fn print_summary(rec: &Recording, r: &Replayed, use_frames: bool) {
    println!(
        "recording: {} firmware={} model={} steps={} frames={} bytes={}",
        rec.file.display(),
        rec.header.firmware,
        &rec.header.model_sha256[..rec.header.model_sha256.len().min(16)],
        rec.steps.len(),
        rec.frames.len(),
        rec.bytes
    );
    println!(
        "replay: from {} steps={} perception_differs={}{}",
        if use_frames { "frames" } else { "features" },
        r.steps,
        r.perception_differs,
        match (rec.end.complete(), r.gap_at) {
            (true, None) => String::new(),
            (_, Some(g)) => format!(
                " incomplete: step {g} is missing (the recorder could not take it); steps before it replayed"
            ),
            (false, None) => " incomplete: the size cap cut the recording; its steps replayed".into(),
        }
    );
    if rec.end.frames_missed > 0 && use_frames {
        println!(
            "replay: {} frame(s) the recorder could not take were replayed from their features",
            rec.end.frames_missed
        );
    }
    println!("recorded: {}", rec.end.result);
    println!("replayed: {}", r.result);
    if r.divergence.is_none() {
        println!("replay: identical bytes ({} steps)", r.steps);
    }
}
